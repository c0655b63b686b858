"""Issue 36 (items 2 and 4, `tables`): the output folder is the tool's own and is replaced as one set; broken
result files are listed, counted as missing, never used as data, and make the exit code 3."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from adadex.analysis import aggregate as agg
from adadex.analysis import output_set, run_curves, tables

CELL = ("main_table", "ours", "sugar_pose2")


def _snapshot(folder: Path) -> dict[str, bytes]:
    return {p.relative_to(folder).as_posix(): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


def _cli(*args: str, cwd: Path) -> subprocess.CompletedProcess:
    """The exact command, as `make tables` runs it."""
    return subprocess.run([sys.executable, "-m", "adadex.analysis.tables", *args], cwd=cwd, capture_output=True,
                          text=True, timeout=300)


def _two_good(res: Path, results_tree) -> None:
    for seed, sr in ((0, 0.4), (1, 0.6)):
        results_tree.write_run(res, *CELL, seed, sr, curve=False)


def _docs_like(folder: Path) -> dict[str, bytes]:
    """A folder like docs/: a README and figures that `tables` did not write."""
    (folder / "figures").mkdir(parents=True)
    (folder / "README.md").write_text("# Docs\n\nhand written\n")
    for i in range(3):
        (folder / "figures" / f"fig{i}.png").write_bytes(b"\x89PNG\r\n\x1a\n" + bytes([i]) * 10)
    return _snapshot(folder)


# ------------------------------------------------------------------------------------------ output folder


def test_a_folder_tables_did_not_make_is_refused_untouched(tmp_path, results_tree):
    res = tmp_path / "results"
    _two_good(res, results_tree)
    docs = tmp_path / "docs_copy"
    before = _docs_like(docs)
    r = _cli("--results", str(res), "--out", str(docs), cwd=tmp_path)
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and str(docs) in lines[0] and output_set.MARKER in lines[0] and "Traceback" not in r.stderr
    assert _snapshot(docs) == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["docs_copy", "results"]  # no temporary sibling either


def test_out_dot_is_refused(tmp_path, results_tree):
    res = tmp_path / "results"
    _two_good(res, results_tree)
    here = tmp_path / "work"
    before = _docs_like(here)
    r = _cli("--results", str(res), "--out", ".", cwd=here)
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1 and "--out ." in r.stderr
    assert _snapshot(here) == before


def test_the_current_folder_is_refused_even_when_marked(tmp_path, results_tree, monkeypatch, capsys):
    res = tmp_path / "results"
    _two_good(res, results_tree)
    out = tmp_path / "out"
    assert tables.main(["--results", str(res), "--out", str(out), "--quick"]) == 0
    before = _snapshot(out)
    monkeypatch.chdir(out)
    assert tables.main(["--results", str(res), "--out", ".", "--quick"]) == 2
    assert "current folder" in capsys.readouterr().err and _snapshot(out) == before


def test_new_empty_marked_and_older_index_folders_are_written(tmp_path, results_tree):
    res = tmp_path / "results"
    _two_good(res, results_tree)
    new = tmp_path / "a" / "new"
    assert tables.main(["--results", str(res), "--out", str(new), "--quick"]) == 0
    assert (new / output_set.MARKER).is_file() and (new / "table1_main.md").is_file()
    (new / "stale.md").write_text("from an older run")  # the set is replaced whole: a stale file goes
    assert tables.main(["--results", str(res), "--out", str(new), "--quick"]) == 0
    assert not (new / "stale.md").exists() and (new / output_set.MARKER).is_file()
    empty = tmp_path / "empty"
    empty.mkdir()
    assert tables.main(["--results", str(res), "--out", str(empty), "--quick"]) == 0
    assert (empty / output_set.MARKER).is_file()
    older = tmp_path / "older"  # written before the marker existed: its README is the tool's index
    older.mkdir()
    (older / "README.md").write_text("# Generated tables and figures\n\nMade by `python -m adadex.analysis.tables "
                                     "--results results`; do not edit by hand (rerun instead).\n")
    assert tables.main(["--results", str(res), "--out", str(older), "--quick"]) == 0
    assert (older / output_set.MARKER).is_file()


def test_the_default_output_folder_carries_the_marker():
    assert (tables.paper.REPO_ROOT / "paper_tables" / "generated" / output_set.MARKER).is_file()


def test_a_failure_mid_run_leaves_the_previous_set_whole(tmp_path, results_tree, monkeypatch):
    res = tmp_path / "results"
    _two_good(res, results_tree)
    out = tmp_path / "out"
    results_tree.run_build(res, out)
    before = _snapshot(out)
    assert any(k.startswith("figures/") for k in before)
    results_tree.write_run(res, *CELL, 2, 0.9, curve=False)  # the next set would differ

    from adadex.analysis import figures

    def boom(*a, **k):
        raise RuntimeError("disk full while drawing")

    monkeypatch.setattr(figures, "following_vs_mapping", boom)
    with pytest.raises(RuntimeError):
        results_tree.run_build(res, out)
    assert _snapshot(out) == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out", "results"]


_KILLER = """
import os, signal, sys
from adadex.analysis import figures, output_set, tables
when = sys.argv[3]
if when == "drawing":
    figures.all_figures = lambda *a, **k: os.kill(os.getpid(), signal.SIGKILL)
else:  # between the two renames of the swap: the previous set is aside, the new one not yet in
    real = os.rename
    def rename(src, dst):
        real(src, dst)
        if ".tables-old." in str(dst):
            os.kill(os.getpid(), signal.SIGKILL)
    output_set.os.rename = rename
tables.build(sys.argv[1], sys.argv[2], sweep_dirs=[], args_line="fixture")
"""


@pytest.mark.parametrize("when", ["drawing", "swapping"])
def test_a_killed_run_leaves_the_previous_set_and_the_next_start_tidies(tmp_path, results_tree, when):
    res = tmp_path / "results"
    _two_good(res, results_tree)
    out = tmp_path / "out"
    results_tree.run_build(res, out)
    before = _snapshot(out)
    r = subprocess.run([sys.executable, "-c", _KILLER, str(res), str(out), when], capture_output=True, text=True,
                       timeout=300)
    assert r.returncode == -9
    left = sorted(p.name for p in tmp_path.iterdir() if p.name.startswith(".out.tables-"))
    kinds = [n.split(".")[2] for n in left]  # the killed run's own siblings: the new set, and the old one if aside
    assert kinds == (["tables-new"] if when == "drawing" else ["tables-new", "tables-old"])
    if when == "drawing":
        assert _snapshot(out) == before
    else:
        assert not out.exists()
        output_set.recover(out)  # put back as it was
        assert _snapshot(out) == before
    assert tables.main(["--results", str(res), "--out", str(out), "--quick"]) == 0
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out", "results"]


# ------------------------------------------------------------------------------------------ broken files


def _rewrite_metrics(d: Path, text: str) -> Path:
    (d / "metrics.json").write_text(text)
    return d / "metrics.json"


def _set_rate(d: Path, key: str, raw: str) -> Path:
    """metrics.json with `key` set to the raw JSON text `raw` (e.g. '"0.9"', 'NaN', '1.7')."""
    m = json.loads((d / "metrics.json").read_text())
    m[key] = "@@"
    return _rewrite_metrics(d, json.dumps(m).replace('"@@"', raw))


@pytest.mark.parametrize("key,raw,problem", [
    ("test_success_rate", '"0.9"', "test_success_rate '0.9' is a str, not a number"),
    ("test_success_rate", "NaN", "test_success_rate is nan, not a finite number"),
    ("test_success_rate", "1.7", "test_success_rate 1.7 outside 0..1"),
    ("test_success_rate", "true", "test_success_rate True is a bool, not a number"),
    ("test_success_rate", "null", "no test_success_rate"),
    ("test_held_rate", '"0.9"', "test_held_rate '0.9' is a str, not a number"),
    ("test_held_rate", "-0.1", "test_held_rate -0.1 outside 0..1"),
])
def test_a_bad_rate_is_listed_counted_missing_and_exits_3(tmp_path, results_tree, capsys, key, raw, problem):
    res = tmp_path / "results"
    _two_good(res, results_tree)
    bad = _set_rate(results_tree.write_run(res, *CELL, 2, 0.9, curve=False), key, raw)
    out = tmp_path / "out"
    assert tables.main(["--results", str(res), "--out", str(out), "--quick"]) == 3
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [f"broken: {bad}: {problem} (run counted as broken, not as data)"]
    t1 = (out / "table1_main.md").read_text()  # written, without the broken run: mean of 40 and 60
    assert "50.0 ± 14.1 (2; 1 broken)" in t1 and "k broken = runs with a broken file" in t1
    readme = (out / "README.md").read_text()
    assert "Runs read: 3 (2 ok, 0 failed, 1 broken)" in readme and f"## {tables.BROKEN_TITLE} (1)" in readme


@pytest.mark.parametrize("text,problem", [
    ('{"exp": "ours", "test_success_rate": 0.9', "unreadable: JSONDecodeError"),
    ("", "unreadable: JSONDecodeError"),
    ("[0.9]", "unreadable: not a JSON object"),
    ("{}", "no test_success_rate"),
])
def test_a_corrupt_metrics_file_is_listed_and_exits_3(tmp_path, results_tree, capsys, text, problem):
    res = tmp_path / "results"
    _two_good(res, results_tree)
    bad = _rewrite_metrics(results_tree.write_run(res, *CELL, 2, 0.9, curve=False), text)
    out = tmp_path / "out"
    assert tables.main(["--results", str(res), "--out", str(out), "--quick"]) == 3
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(f"broken: {bad}: {problem}")
    t1 = (out / "table1_main.md").read_text()  # its budget is unreadable too: a block of budget `unknown`
    assert "50.0 ± 14.1 (2)" in t1 and "budget `unknown`" in t1 and "— (0; 1 broken)" in t1


def test_every_broken_file_gets_its_own_line(tmp_path, results_tree):
    res = tmp_path / "results"
    _two_good(res, results_tree)
    a = _set_rate(results_tree.write_run(res, *CELL, 2, 0.9, curve=False), "test_success_rate", '"0.9"')
    b = _rewrite_metrics(results_tree.write_run(res, *CELL, 3, 0.9, curve=False), "{")
    c = results_tree.write_run(res, "main_table", "ours", "sugar_pose1", 0, 0.5) / "curve.csv"
    c.write_text(c.read_text()[:-9])
    r = _cli("--results", str(res), "--out", str(tmp_path / "out"), cwd=tmp_path)
    assert r.returncode == 3 and "Traceback" not in r.stderr
    lines = [ln for ln in r.stderr.splitlines() if ln.startswith("broken: ")]  # (matplotlib may warn too)
    assert len(lines) == 3 and all(any(ln.startswith(f"broken: {p}: ") for ln in lines) for p in (a, b, c))
    assert (tmp_path / "out" / "table1_main.md").is_file()


def test_good_results_exit_0_and_empty_curve_cells_are_not_broken(tmp_path, results_tree, capsys):
    res = tmp_path / "results"
    d = results_tree.write_run(res, *CELL, 0, 0.5)
    lines = (d / "curve.csv").read_text().splitlines()
    cols = lines[0].split(",")
    blank = [v if c in ("step", "success_rate") else "" for c, v in zip(cols, lines[1].split(","))]
    (d / "curve.csv").write_text("\n".join([lines[0], ",".join(blank), *lines[2:]]) + "\n")  # columns not logged
    assert tables.main(["--results", str(res), "--out", str(tmp_path / "out"), "--quick"]) == 0
    assert capsys.readouterr().err == "" and run_curves.load_curve(d) is not None


def _truncate(path: Path, how: str) -> None:
    lines = path.read_text().splitlines()
    if how == "short last row":
        lines[-1] = ",".join(lines[-1].split(",")[:2])
    elif how == "missing column":
        lines = [",".join(c for i, c in enumerate(r.split(",")) if i != 1) for r in lines]  # success_rate
    elif how == "non-numeric cell":
        lines[5] = lines[5].replace(lines[5].split(",")[1], "0.4x", 1)
    elif how == "cut mid-number":
        path.write_text("\n".join(lines)[:-3])
        return
    elif how == "rate outside 0..1":
        lines[5] = ",".join([lines[5].split(",")[0], "1.7", *lines[5].split(",")[2:]])
    path.write_text("\n".join(lines) + "\n")


@pytest.mark.parametrize("how,problem", [
    ("short last row", "line 42 has 2 fields, the header 5"),
    ("missing column", "missing column(s) success_rate"),
    ("non-numeric cell", "line 6, column success_rate: '0.4x' is not a finite number"),
    ("cut mid-number", "line 42 has no line end (file cut short)"),
    ("rate outside 0..1", "line 6, column success_rate: 1.7 outside 0..1"),
])
def test_a_truncated_curve_is_listed_and_never_drawn(tmp_path, results_tree, capsys, how, problem):
    res = tmp_path / "results"
    d = results_tree.write_run(res, *CELL, 0, 0.5)  # the only curve of its figure
    _truncate(d / "curve.csv", how)
    out = tmp_path / "out"
    assert tables.main(["--results", str(res), "--out", str(out)]) == 3
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [f"broken: {d / 'curve.csv'}: {problem} (not drawn; the run's metrics are used)"]
    assert run_curves.load_curve(d) is None
    assert not list((out / "figures").glob("curves_*.png"))  # the learning-curve figure had only this curve
    assert "figure figures/curves_main_table_cpu.png (learning curves, sweep main_table" in (out / "README.md").read_text()
    assert "50.0 ± – (1)" in (out / "table1_main.md").read_text()  # its metrics.json is whole: still a value


def test_a_truncated_episode_trace_is_not_drawn(tmp_path, results_tree, capsys):
    res = tmp_path / "results"
    d = results_tree.write_run(res, *CELL, 0, 0.5, trace=True)
    _truncate(d / "episode_trace.csv", "short last row")
    assert tables.main(["--results", str(res), "--out", str(tmp_path / "out")]) == 3
    assert capsys.readouterr().err.startswith(f"broken: {d / 'episode_trace.csv'}: line 81 has 2 fields")
    assert run_curves.load_trace(d) is None and not list((tmp_path / "out" / "figures").glob("following_vs_mapping_*.png"))


def test_a_corrupt_selection_file_is_listed(tmp_path, results_tree, capsys):
    res = tmp_path / "results"
    _two_good(res, results_tree)
    sel = res / "selection" / "offline" / "selection.json"
    sel.parent.mkdir(parents=True)
    sel.write_text('{"backend": "offline", "tasks": {')
    assert tables.main(["--results", str(res), "--out", str(tmp_path / "out"), "--quick"]) == 3
    assert capsys.readouterr().err.startswith(f"broken: {sel}: unreadable: JSONDecodeError")


def test_a_failed_run_is_not_a_broken_file(tmp_path, results_tree, capsys):
    res = tmp_path / "results"
    _two_good(res, results_tree)
    results_tree.write_run(res, *CELL, 2, 0.0, curve=False, status="failed")
    assert tables.main(["--results", str(res), "--out", str(tmp_path / "out"), "--quick"]) == 0
    assert capsys.readouterr().err == ""
    assert "50.0 ± 14.1 (2; 1 failed)" in (tmp_path / "out" / "table1_main.md").read_text()


def test_a_non_numeric_test_sigma_raises_nothing(tmp_path, results_tree):
    res = tmp_path / "results"
    d = results_tree.write_run(res, *CELL, 0, 0.5, curve=False)
    _set_rate(d, "test_sigma", '"zero"')
    runs = agg.load_results(res).runs
    assert runs.iloc[0]["status"] == "ok" and not runs.iloc[0]["fixed_pose"]
