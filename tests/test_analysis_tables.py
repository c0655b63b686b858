"""make tables: aggregation, refusal of mixed budgets, missing/failed reporting, LaTeX shape, figures, determinism."""

from __future__ import annotations

import json
import re

import numpy as np
import pandas as pd
import pytest

from adadex.analysis import aggregate as agg
from adadex.analysis import grid, output_set, paper, run_curves, tables

ENVS = list(paper.ENVS)


# ------------------------------------------------------------------------------------------ fixtures


def test_fixture_configs_are_the_presets(hydra_ctx, results_tree):
    from hydra import compose

    for exp, (mode, z, kind) in results_tree.FIXTURE_CONFIG.items():
        cfg = compose("config", overrides=[f"+exp={exp}"])
        assert (cfg.curriculum.mode, cfg.curriculum.zeta, cfg.reward.kind) == (mode, z, kind), exp


# --------------------------------------------------------------------------------------------- tests


def test_paper_csvs_consistent():
    for spec in paper.ENV_TABLES:
        ref = paper.env_table(spec)
        for exp, _ in spec.rows:
            vals = [ref[(exp, e)] for e in ENVS]
            assert abs(np.mean(vals) - ref[(exp, "avg")]) < 0.01, (spec.key, exp)
    assert paper.env_table(paper.TABLE1)[("ours", "sugar_pose2")] == 98.61
    sk = paper.skill_selection()
    for t in paper.TASKS:
        assert sum(sk[(s, t)] for s in paper.SKILLS) == 100
    assert paper.selection_success()[("vlm", "T2")] == 76
    rr = paper.real_robot()
    assert set(rr["note"]) == {"hardware: not reproducible in simulation"}


def test_mean_std_count(tmp_path, results_tree):
    res = tmp_path / "results"
    for seed, sr in enumerate([0.5, 0.7, 0.9]):
        results_tree.write_run(res, "main_table", "ours", "sugar_pose2", seed, sr, curve=False)
    results_tree.write_run(res, "main_table", "ours", "bleach_pose1", 0, 0.25, curve=False)
    cells = agg.aggregate(agg.load_results(res)).set_index(["exp", "env"])
    c = cells.loc[("ours", "sugar_pose2")]
    assert c["mean_pct"] == pytest.approx(70.0)
    assert c["std_pct"] == pytest.approx(20.0)  # ddof=1: sqrt((400+0+400)/2)
    assert c["n"] == 3 and c["seeds"] == "0,1,2"
    one = cells.loc[("ours", "bleach_pose1")]
    assert one["n"] == 1 and np.isnan(one["std_pct"])
    assert tables.cell_text(70.0, 20.0, 3) == "70.0 ± 20.0 (3)"
    assert tables.cell_text(25.0, float("nan"), 1) == "25.0 ± – (1)"


def test_mixed_budgets_refused_or_split(tmp_path, results_tree):
    res = tmp_path / "results"
    results_tree.write_run(res, "main_table", "ours", "sugar_pose2", 0, 0.5, budget="cpu", curve=False)
    results_tree.write_run(res, "main_table", "ours", "sugar_pose2", 1, 0.9, budget="paper", curve=False)
    results = agg.load_results(res)
    with pytest.raises(agg.MixedBudgetError, match=r"main_table/ours/sugar_pose2 mixes budgets cpu, paper"):
        agg.aggregate(results, strict_budget=True)
    cells = agg.aggregate(results)
    assert sorted(cells["budget"]) == ["cpu", "paper"] and list(cells["n"]) == [1, 1]
    r = results_tree.run_build(res, tmp_path / "out")
    md = (tmp_path / "out" / "table1_main.md").read_text()
    assert "budget `cpu`" in md and "budget `paper`" in md
    assert any("mixes budgets" in n for n in r["issues"]["Notes"])
    assert tables.main(["--results", str(res), "--out", str(tmp_path / "o2"), "--strict-budget", "--quick"]) == 2


def test_missing_seed_and_failed_reported(tmp_path, results_tree):
    res = tmp_path / "results"
    for seed in range(3):
        results_tree.write_run(res, "main_table", "ours", "sugar_pose2", seed, 0.8, curve=False)
    for seed in (0, 2):
        results_tree.write_run(res, "main_table", "ours", "sugar_pose1", seed, 0.6, curve=False)
    results_tree.write_run(res, "main_table", "vividex", "sugar_pose1", 0, 0.0, curve=False, status="failed")
    dead = res / "main_table" / "vividex" / "sugar_pose2" / "seed_1"
    dead.mkdir(parents=True)
    (dead / "FAILED.json").write_text(json.dumps({"error": "worker killed"}))
    kept = res / "main_table" / "ours" / "sugar_pose2" / "seed_2"
    (kept / "failed.json").write_text(json.dumps({"status": "failed", "error": "OOM on retry"}))
    results = agg.load_results(res)
    assert len(results.failed) == 2
    missing = grid.missing_report(results, sweep_dirs=[])
    assert "missing seeds 1 in main_table/ours/sugar_pose1 (budget cpu): 2/3 present" in missing
    assert any(m.startswith("missing cell main_table/vividex_curriculum/mustard_pose1") for m in missing)
    failed = grid.failed_report(results)
    assert any("worker killed" in f and "vividex/sugar_pose2/seed_1" in f for f in failed)
    assert any("NaN in simulation" in f for f in failed)
    assert any("later attempt failed in main_table/ours/sugar_pose2/seed_2" in f and "OOM on retry" in f for f in failed)
    cells = agg.aggregate(results).set_index(["exp", "env"])
    assert cells.loc[("vividex", "sugar_pose1"), "n"] == 0 and cells.loc[("vividex", "sugar_pose1"), "n_failed"] == 1
    results_tree.run_build(res, tmp_path / "out")
    readme = (tmp_path / "out" / "README.md").read_text()
    assert "## Failed runs (3)" in readme and "missing seeds 1 in main_table/ours/sugar_pose1" in readme
    assert "— (0; 1 failed)" in (tmp_path / "out" / "table1_main.md").read_text()


def test_sweep_definition_grid(tmp_path, results_tree):
    res = tmp_path / "results"
    results_tree.write_run(res, "myscan", "ours", "bleach_pose1", 0, 0.5, curve=False)
    sd = tmp_path / "sweep"
    sd.mkdir()
    (sd / "myscan.yaml").write_text("# @package _global_\nhydra:\n  sweeper:\n    params:\n      +exp: ours,direct\n"
                                    "      env: bleach_pose1\n      seed: range(2)\n")
    assert grid._parse_values("seed", "range(1, 7, 2)") == ["1", "3", "5"] and grid._parse_values("seed", [0, 1]) == ["0", "1"]
    assert grid._parse_values("seed", "choice(3,4)") == ["3", "4"] and grid._parse_values("env", "a") == ["a"]
    missing = grid.missing_report(agg.load_results(res), sweep_dirs=[sd])
    assert "missing seeds 1 in myscan/ours/bleach_pose1 (budget cpu): 1/2 present" in missing
    assert any("myscan/direct/bleach_pose1" in m for m in missing)


def _tex_cells(row: str) -> int:
    n = 0
    for c in re.split(r"(?<!\\)&", row):
        m = re.match(r"\\multicolumn\{(\d+)\}", c.strip())
        n += int(m.group(1)) if m else 1
    return n


def _check_latex(text: str) -> None:
    begins = re.findall(r"\\begin\{(\w+\*?)\}", text)
    ends = re.findall(r"\\end\{(\w+\*?)\}", text)
    assert sorted(begins) == sorted(ends) and begins
    stack = []
    for kind, name in re.findall(r"\\(begin|end)\{(\w+\*?)\}", text):
        if kind == "begin":
            stack.append(name)
        else:
            assert stack.pop() == name
    assert not stack
    for block in re.findall(r"\\begin\{tabular\}\{([^}]*)\}(.*?)\\end\{tabular\}", text, re.S):
        ncol = len(re.sub(r"[^lcr]", "", block[0]))
        for line in block[1].splitlines():
            line = line.strip()
            if line.endswith("\\\\"):
                assert _tex_cells(line[:-2]) == ncol, line
    # no unescaped specials outside math/commands
    body = re.sub(r"\\label\{[^}]*\}", "", re.sub(r"\$[^$]*\$", "", text))
    assert not re.search(r"(?<!\\)[%_#]", body), "unescaped special character"
    for cap in re.findall(r"\\caption\{(.*)\}", text):
        assert not re.search(r"(?<!\\)&", cap)


def test_outputs_latex_and_figures(tmp_path, results_tree):
    res = results_tree.realistic_tree(tmp_path / "results")
    out = tmp_path / "out"
    r = results_tree.run_build(res, out)
    for key in ("table1_main", "table2_ablation", "table3_skill_selection", "table4_selection_success", "table5_real_robot"):
        assert (out / f"{key}.md").is_file()
        _check_latex((out / f"{key}.tex").read_text())
    t1 = (out / "table1_main.md").read_text()
    assert "Ours (this suite)" in t1 and "Ours (paper)" in t1 and "85.12" in t1 and "git commit abc1234def" in t1
    assert "budget `cpu`" in t1
    t3 = (out / "table3_skill_selection.md").read_text()
    assert "| Skill 1 (bottom), offline (this suite) | 28 (25) |" in t3
    t4 = (out / "table4_selection_success.md").read_text()
    assert "Random selection (this suite) | 44 (25)" in t4
    t5 = (out / "table5_real_robot.md").read_text()
    assert "not reproducible in simulation" in t5 and "`deploy/sugar_pose2/`" in t5
    figs = sorted(p.name for p in (out / "figures").glob("*.png"))
    assert "curriculum_curriculum_figure_cpu.png" in figs
    assert "following_vs_mapping_sugar_pose2.png" in figs
    assert "bars_ours_vs_paper_table1_main_cpu.png" in figs and "curves_main_table_cpu.png" in figs
    for f in figs:
        assert (out / "figures" / f).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    readme = (out / "README.md").read_text()
    assert "Runs read: 160 (160 ok, 0 failed)" in readme and "figures/curriculum_curriculum_figure_cpu.png" in readme
    assert r["issues"]["Missing cells and seeds"] == []


def test_deterministic(tmp_path, results_tree):
    res = results_tree.realistic_tree(tmp_path / "results", small=True)
    out = tmp_path / "out"
    results_tree.run_build(res, out)
    first = {p.relative_to(out): p.read_bytes() for p in sorted(out.rglob("*")) if p.is_file()}
    results_tree.run_build(res, out)
    second = {p.relative_to(out): p.read_bytes() for p in sorted(out.rglob("*")) if p.is_file()}
    assert first.keys() == second.keys() and all(first[k] == second[k] for k in first)
    assert sum(1 for k in first if str(k).endswith(".png")) == 8  # 7 paper figures + the diagnosis of `ours`


def test_tensorboard_fallback(tmp_path, results_tree):
    from tensorboard.compat.proto import event_pb2, summary_pb2
    from tensorboard.summary.writer.event_file_writer import EventFileWriter

    res = tmp_path / "results"
    d = results_tree.write_run(res, "main_table", "ours", "sugar_pose2", 0, 0.5, curve=False)
    w = EventFileWriter(str(d / "tb"))
    for step in (0, 100, 200):
        for tag, v in (("curve/success_rate", step / 400), ("curve/sigma", 0.0), ("train/loss", 1.0)):
            s = summary_pb2.Summary(value=[summary_pb2.Summary.Value(tag=tag, simple_value=v)])
            w.add_event(event_pb2.Event(step=step, wall_time=0.0, summary=s))
    w.close()
    c = run_curves.load_curve(d)
    assert list(c["step"]) == [0, 100, 200] and c["success_rate"].iloc[-1] == pytest.approx(0.5)
    assert "loss" not in c.columns


def test_empty_results(tmp_path, capsys):
    res = tmp_path / "results"
    res.mkdir()
    out = tmp_path / "out"
    assert tables.main(["--results", str(res), "--out", str(out)]) == 0
    assert "no results" in capsys.readouterr().out
    t1 = (out / "table1_main.md").read_text()
    assert "(this suite)" not in t1 and "Ours (paper)" in t1 and "paper rows only" in t1
    _check_latex((out / "table1_main.tex").read_text())
    assert "Runs read: none." in (out / "README.md").read_text()


def test_missing_results_folder_is_refused_and_nothing_written(tmp_path, capsys):
    out = tmp_path / "out"
    out.mkdir()
    (out / "table1_main.md").write_text("kept")
    assert tables.main(["--results", str(tmp_path / "typo"), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "no such folder" in err and len(err.strip().splitlines()) == 1
    assert [p.name for p in out.iterdir()] == ["table1_main.md"] and (out / "table1_main.md").read_text() == "kept"


def test_quick_markdown_only(tmp_path, capsys, results_tree):
    res = tmp_path / "make_run"
    results_tree.write_run(res, "single", "ours", "sugar_pose2", 0, 0.5)
    out = tmp_path / "out"
    assert tables.main(["--results", str(res), "--out", str(out), "--quick", "--all-runs"]) == 0  # make run: a trial folder
    printed = capsys.readouterr().out
    assert "sugar_pose2" in printed and "50.0 ± – (1)" in printed and "98.61" in printed
    assert {p.suffix for p in out.rglob("*") if p.is_file() and p.name != output_set.MARKER} == {".md"}


def test_beyond_table_charges_pretrain_steps(tmp_path, results_tree):
    """The beyond-the-paper table: exact first success / 80 % steps of the search, pretrain steps charged to
    the residual variant, PPO's test-only 80 % as an upper bound."""
    import json

    from adadex.analysis import beyond

    res = tmp_path / "results"
    d = res / "beyond" / "demo_edit_oc" / "mustard_pose1" / "seed_0"
    d.mkdir(parents=True)
    rows = pd.DataFrame(dict(step=[4000, 8000, 12000], success_rate=[0.1, 0.5, 0.9], sigma=[1.0] * 3,
                             demo_progress=[""] * 3, contact_rate=[""] * 3, test_success_rate=[0.3, 0.8, 0.9]))
    rows.to_csv(d / "curve.csv", index=False)
    base = dict(env="mustard_pose1", seed=0, test_episodes=20, wall_clock_s=1.0, git_commit="x", machine="m",
                versions={}, config_hash="h", sweep="beyond", status="ok")
    (d / "metrics.json").write_text(json.dumps(dict(base, exp="demo_edit_oc", budget="search", total_steps=12000,
                                                    test_success_rate=0.85, first_success_step=1500,
                                                    steps_to_test_80=8000, eval_sigma=1.0, algo="edit_search")))
    d2 = results_tree.write_run(res, "beyond", "residual_edit_oc", "mustard_pose1", 0, 0.9, budget="residual", steps=6000,
                                current=False)  # the version-1 reference, as the search it builds on
    m = json.loads((d2 / "metrics.json").read_text())
    m.update(pretrain_steps=12000, pretrain_first_success_step=1500, test_sigma=1.0)
    (d2 / "metrics.json").write_text(json.dumps(m))
    results_tree.write_run(res, "beyond", "ours_fixed", "mustard_pose1", 0, 0.0, steps=5000, current=False)
    runs = beyond.run_table(agg.load_results(res)).set_index("exp")
    assert runs.loc["demo_edit_oc", "first_success_step"] == 1500
    assert runs.loc["demo_edit_oc", "steps_to_80_test"] == "8.0k" and runs.loc["demo_edit_oc", "steps_to_80_train"] == 12000
    assert runs.loc["residual_edit_oc", "total_steps"] == 18000 and runs.loc["residual_edit_oc", "first_success_step"] == 1500
    assert runs.loc["residual_edit_oc", "steps_to_80_test"] == "<= 18k"
    assert runs.loc["ours_fixed", "steps_to_80_test"] == "-"
    md = beyond.table_md(runs.reset_index())
    assert "edit search (CEM), object-centric" in md and "85 %" in md
    ((path, ref),) = beyond.curves_figure(agg.load_results(res), runs.reset_index(), tmp_path / "fig")  # one reference
    assert path.name == "beyond_curves.png" and path.is_file() and ref == "v1"


def test_missing_report_lists_only_defined_cells(tmp_path, results_tree):
    """Issue 15.6: cells a sweep does not define, and budgets a defined cell never ran at, are not 'missing'."""
    res = tmp_path / "results"
    sd = tmp_path / "sweep"
    sd.mkdir()
    (sd / "scan.yaml").write_text("hydra:\n  sweeper:\n    params:\n      +exp: a,b\n      env: sugar_pose1\n      seed: range(2)\n")
    for seed in (0, 1):
        results_tree.write_run(res, "scan", "a", "sugar_pose1", seed, 0.5, budget="short", curve=False)
    results_tree.write_run(res, "scan", "b", "sugar_pose1", 0, 0.5, budget="long", curve=False)
    results_tree.write_run(res, "scan", "extra", "sugar_pose1", 0, 0.5, budget="cpu", curve=False)  # not in the definition
    results_tree.write_run(res, "free_check", "x", "sugar_pose1", 1, 0.5, curve=False)  # a sweep without a definition
    missing = grid.missing_report(agg.load_results(res), sweep_dirs=[sd])
    assert missing == ["missing seeds 1 in scan/b/sugar_pose1 (budget long): 1/2 present"]


def test_reference_versions_and_full_commits_in_captions(tmp_path, results_tree):
    res = tmp_path / "results"
    v1 = json.loads((paper.REPO_ROOT / "adadex" / "data" / "reference_versions_v1.json").read_text())["references"]
    d0 = results_tree.write_run(res, "main_table", "ours", "sugar_pose2", 0, 0.5, curve=False, current=False)
    d1 = results_tree.write_run(res, "main_table", "ours", "sugar_pose2", 1, 0.7, curve=False, current=False)
    m = json.loads((d1 / "metrics.json").read_text())
    m.update(reference_hash="feedfacefeedface", git_commit="a" * 40 + "-dirty", eval_sigma=0.0)
    (d1 / "metrics.json").write_text(json.dumps(m))
    results = agg.load_results(res)
    runs = results.runs.set_index("seed")
    assert runs.loc[0, "reference"] == "v1" and runs.loc[0, "reference_hash"] == v1["sugar_pose2"]  # no hash: v1
    assert runs.loc[1, "reference"] == "feedfacefeed" and bool(runs.loc[1, "dirty"]) and bool(runs.loc[1, "fixed_pose"])
    cells = agg.aggregate(results)
    assert len(cells) == 2 and set(cells["n"]) == {1}  # two reference versions never share a cell
    md, tex, _ = tables.env_table(paper.ENV_TABLES[0], cells)
    assert "a" * 40 + "-dirty" in md and "robot reference v1" in md and "robot reference feedfacefeed" in md
    assert "[d,h,f]" in md and "[d] from a tree with uncommitted changes" in md
    _check_latex(tex)
    assert d0.is_dir()


def test_cells_show_the_held_rate_and_tag_runs_without_it(tmp_path, results_tree):
    """A run that measured the held rate counts with it (here below its lifted-at-some-step rate); a cell of runs
    from before it existed keeps the lifted-once rate and is tagged [l], explained in the caption."""
    res = tmp_path / "results"
    for seed, (sr, held) in enumerate([(0.9, 0.6), (0.8, 0.4)]):
        results_tree.write_run(res, "main_table", "ours", "sugar_pose2", seed, sr, curve=False, held=held)
    for seed in (0, 1):
        results_tree.write_run(res, "main_table", "vividex", "sugar_pose2", seed, 0.5, curve=False, held=None)
    cells = agg.aggregate(agg.load_results(res)).set_index("exp")
    assert cells.loc["ours", "mean_pct"] == pytest.approx(50.0) and "l" not in cells.loc["ours", "tags"].split(",")
    assert cells.loc["vividex", "mean_pct"] == pytest.approx(50.0) and "l" in cells.loc["vividex", "tags"].split(",")
    md, _, _ = tables.env_table(paper.ENV_TABLES[0], cells.reset_index())
    assert "[l] lifted at some step" in md


def test_a_duplicated_seed_folder_is_not_counted_as_data(tmp_path, results_tree):
    import shutil

    res = tmp_path / "results"
    for seed, sr in enumerate([0.8, 0.9, 0.85]):
        d = results_tree.write_run(res, "main_table", "ours", "sugar_pose2", seed, sr, curve=False)
    shutil.copytree(d, d.parent / "seed_2_copy")  # the same run twice (metrics say seed 2)
    results = agg.load_results(res)
    cell = agg.aggregate(results).iloc[0]
    assert (cell["n"], cell["seeds"], cell["n_failed"]) == (2, "0,1", 2)
    assert sum("duplicate seed 2" in n for n in results.notes) == 2


def test_a_held_rate_outside_0_1_is_a_broken_result(tmp_path, results_tree):
    res = tmp_path / "results"
    results_tree.write_run(res, "main_table", "ours", "sugar_pose2", 0, 0.5, curve=False, held=1.7)
    runs = agg.load_results(res).runs
    assert runs.iloc[0]["status"] == agg.BROKEN and "test_held_rate 1.7 outside 0..1" in str(runs.iloc[0]["error"])


def test_beyond_table_has_a_caption_and_commits(tmp_path, results_tree):
    from adadex.analysis import beyond

    res = tmp_path / "results"
    results_tree.write_run(res, "beyond", "ours_fixed", "mustard_pose1", 0, 0.0, steps=5000, current=False)
    results = agg.load_results(res)
    md = beyond.table_md(beyond.run_table(results), results)
    assert md.startswith("**Beyond the paper: steps and final test per variant**")
    assert "Provenance" in md and "abc1234def" in md and "| v1 |" in md


def test_curriculum_figure_chooses_runs_by_their_config_not_their_name(tmp_path, results_tree):
    from adadex.analysis import figures

    res = tmp_path / "results"
    for seed in range(2):
        for exp, (mode, z, kind) in {"scan_a": ("curriculum", 0.6, "following"), "zeta_0.7": ("curriculum", 0.7, "mapping"),
                                     "straight": ("direct", 0.8, "following")}.items():
            d = results_tree.write_run(res, "curriculum_figure", exp, "sugar_pose1", seed, 0.5, zeta=z)
            (d / "config.yaml").write_text(f"curriculum:\n  mode: {mode}\n  zeta: {z}\nreward:\n  kind: {kind}\n")
        results_tree.write_run(res, "curriculum_figure", "zeta_0.9", "sugar_pose2", seed, 0.5, zeta=0.9)
        (res / "curriculum_figure" / "zeta_0.9" / "sugar_pose2" / f"seed_{seed}" / "config.yaml").unlink()  # a pre-ad91da1 run
    results = agg.load_results(res)
    runs = agg.curriculum_runs(results.ok)
    assert sorted(set(runs["exp"])) == ["scan_a", "straight"]
    assert figures._curriculum_lines(runs) == [("scan_a", "$\\zeta$ = 0.6", False),
                                               ("straight", "direct ($\\sigma$ = 1 from the start)", True)]
    notes: list[str] = []
    produced = figures.curriculum_figure(results, tmp_path / "figs", notes)
    assert len(produced) == 1 and produced[0][2] == 4, (produced, notes)


def test_curriculum_figure_skip_names_the_sweep_it_draws(tmp_path, results_tree):
    """Issue 34: the skip line named edit-policy runs as curriculum candidates; it names the sweep it looked for."""
    from adadex.analysis import figures

    res = tmp_path / "results"
    d = results_tree.write_run(res, "main_table", "ours", "sugar_pose1", 0, 0.5)
    (d / "config.yaml").write_text("curriculum:\n  mode: curriculum\n  zeta: 0.9\nreward:\n  kind: following\n")
    for exp in ("edit_policy_yaw", "edit_policy_yaw_residual"):  # their configs have a curriculum too: not PPO's
        d = results_tree.write_run(res, "beyond", exp, "sugar_pose1", 0, 0.9)
        (d / "config.yaml").write_text("algo:\n  name: edit_policy\ncurriculum:\n  mode: curriculum\n"
                                       "reward:\n  kind: following\n")
    d = results_tree.write_run(res / "diagnosis", "probe", "zeta_0.7", "sugar_pose1", 0, 0.5)  # no table's data
    (d / "config.yaml").write_text("curriculum:\n  mode: curriculum\n  zeta: 0.7\nreward:\n  kind: following\n")
    results = agg.load_results(res)
    assert "probe" not in set(results.runs["sweep"]) and len(results.runs) == 3
    notes: list[str] = []
    assert figures.curriculum_figure(results, tmp_path / "figs", notes) == []
    assert len(notes) == 1 and "it draws sweep curriculum_figure (python run.py -m +sweep=curriculum_figure)" in notes[0]
    assert "(ours in main_table)" in notes[0] and "edit_policy" not in notes[0], notes


def test_analysis_reads_config_fields_and_flags_an_unreadable_config(tmp_path, results_tree):
    res = tmp_path / "results"
    results_tree.write_run(res, "s", "zeta_0.6", "sugar_pose1", 0, 0.5, zeta=0.6)
    bad = results_tree.write_run(res, "s", "ours", "sugar_pose1", 1, 0.5)
    (bad / "config.yaml").write_text("curriculum: [unclosed\n")
    runs = agg.load_results(res).runs.set_index("seed")
    assert (runs.loc[0, "curriculum_mode"], runs.loc[0, "zeta"], runs.loc[0, "reward_kind"]) == ("curriculum", 0.6, "following")
    assert runs.loc[1, "status"] == agg.BROKEN and "config.yaml unreadable" in runs.loc[1, "error"]


def test_learning_curves_show_checkpoint_tests(tmp_path, results_tree):
    from adadex.analysis import figures

    res = tmp_path / "results"
    for seed in range(2):
        d = results_tree.write_run(res, "probe", "ours", "mustard_pose1", seed, 0.5)
        m = json.loads((d / "metrics.json").read_text())
        m["test_curve"] = [{"step": s, "test_success_rate": v, "test_episodes": 2, "test_steps": 160}
                           for s, v in ((50_000, 0.0), (100_000, 1.0), (200_000, 0.5))]
        (d / "metrics.json").write_text(json.dumps(m))
    plain = results_tree.write_run(res, "probe", "ours", "cracker_pose2", 0, 0.5)
    assert run_curves.load_test_curve(plain) is None
    tc = run_curves.load_test_curve(res / "probe" / "ours" / "mustard_pose1" / "seed_1")
    assert list(tc["step"]) == [50_000, 100_000, 200_000] and tc["test_success_rate"].max() == 1.0
    notes: list[str] = []
    produced = figures.learning_curves(agg.load_results(res), tmp_path / "figs", notes)
    assert len(produced) == 1 and produced[0][2] == 3 and not notes


def test_sigma_one_results_tested_before_the_start_fix_are_tagged(tmp_path, results_tree):
    """Tag [o]: a sigma > 0 test run by code without the start-clearance fix (some poses started inside the robot);
    not for a fixed-pose test, a test by code with the fix, or one that reports its start redraws."""
    res = tmp_path / "results"
    cases = {0: (agg.HISTORY_FIX_COMMIT, 1.0, {}), 1: (agg.START_FIX_COMMIT, 1.0, {}),
             2: (agg.HISTORY_FIX_COMMIT, 0.0, {}), 3: (agg.HISTORY_FIX_COMMIT, 1.0, {"test_start_redraws": 0})}
    for seed, (commit, sigma, extra) in cases.items():
        d = results_tree.write_run(res, "beyond", "demo_edit_oc", "mustard_pose1", seed, 0.5, curve=False)
        m = json.loads((d / "metrics.json").read_text())
        m.update(git_commit=commit, test_sigma=sigma, **extra)
        (d / "metrics.json").write_text(json.dumps(m))
    runs = agg.load_results(res).runs.set_index("seed")
    assert [bool(runs.loc[s, "before_start_fix"]) for s in cases] == [True, False, False, False]
    assert agg.run_tags(runs.loc[[0]]) == "o" and "o" not in agg.run_tags(runs.loc[[1, 2, 3]])
    assert "[o] tested at sigma > 0 before the start-clearance fix" in agg.tags_legend(["o"])


def test_tables_read_only_the_declared_sweeps_and_budgets(tmp_path, capsys, results_tree):
    """`make tables` reads the sweep folders and budgets of aggregate.TABLE_SOURCES only: a run in an undeclared
    results sub-folder, and one at a budget its table does not declare, are skipped, each with its reason, on
    the console and in the index; the declared run is read."""
    res = tmp_path / "results"
    results_tree.write_run(res, "main_table", "ours", "sugar_pose2", 0, 0.5)  # Table I at budget cpu: read
    smoke = results_tree.write_run(res, "main_table", "ours", "sugar_pose2", 1, 0.9, budget="smoke")
    results_tree.write_run(res, "free_probe", "ours", "sugar_pose2", 0, 0.7)
    results_tree.write_run(res / "diagnosis", "learning_check", "ours", "sugar_pose2", 0, 0.7)
    out = tmp_path / "out"
    assert tables.main(["--results", str(res), "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    want = [f"{res.as_posix()}/free_probe: not a sweep folder any table or figure declares (aggregate.TABLE_SOURCES) "
            "(1 run not read)",
            f"{res.as_posix()}/diagnosis: diagnosis, read by no table (1 run not read)",
            f"{smoke.as_posix()}: budget smoke, Table I declares cpu, paper"]
    readme = (out / "README.md").read_text()
    for line in want:
        assert f"  {line}\n" in printed and f"- {line}\n" in readme
    assert f"## {tables.SKIPPED_TITLE} (3)" in readme and "- Table I (table1_main" in readme
    results = agg.load_results(res, sources=agg.TABLE_SOURCES)
    assert list(results.runs["run_dir"]) == ["main_table/ours/sugar_pose2/seed_0"]
    assert "50.0 ± – (1)" in (out / "table1_main.md").read_text() and "free_probe" not in (out / "summary.md").read_text()
    assert set(agg.load_results(res).runs["sweep"]) == {"main_table", "free_probe"}  # a library caller: every run
    assert tables.main(["--results", str(res), "--out", str(tmp_path / "all"), "--quick", "--all-runs"]) == 0
    assert "free_probe" in (tmp_path / "all" / "summary.md").read_text()


def test_paper_tables_take_only_like_with_like(tmp_path, results_tree):
    """Tables I, II and the curriculum figure read runs on today's shipped reference, from a clean tree, tested
    after the fixes; an older run stays in results/ and is listed as skipped with what makes it history. Other
    tables (beyond the paper) keep reading their older runs, each in a cell of its own reference."""
    res = tmp_path / "results"
    results_tree.write_run(res, "main_table", "ours", "sugar_pose2", 0, 0.5)
    old = results_tree.write_run(res, "main_table", "ours", "sugar_pose2", 1, 0.9, current=False)
    dirty = results_tree.write_run(res, "main_table", "ours", "sugar_pose2", 2, 0.9)
    m = json.loads((dirty / "metrics.json").read_text())
    (dirty / "metrics.json").write_text(json.dumps({**m, "git_commit": "b" * 40 + "-dirty"}))
    results_tree.write_run(res, "beyond", "ours_fixed", "sugar_pose2", 0, 0.0, current=False)
    results = agg.load_results(res, sources=agg.TABLE_SOURCES)
    cells = agg.aggregate(results).set_index(["sweep", "exp"])
    assert cells.loc[("main_table", "ours"), "n"] == 1 and cells.loc[("main_table", "ours"), "reference"] == "v3"
    assert cells.loc[("beyond", "ours_fixed"), "reference"] == "v1"
    history = [s for s in results.skipped if "history, not like with like" in s]
    assert len(history) == 2
    assert any(s.startswith(f"{old.as_posix()}: reference v1 (the shipped one is v3), tested before the history") for s in history)
    assert any(s.startswith(f"{dirty.as_posix()}: a dirty tree:") for s in history)
