"""`make matrix` (adadex.matrix): which cells of the tables are missing or stale, the plan, and running them.

Everything writes into temporary results / runs folders (never the repository's results/)."""

from __future__ import annotations

import io
import json
import sys
import time
from pathlib import Path

import pytest

from adadex import matrix
from adadex.run_identity import TRAINING_VERSION

ROOT = Path(__file__).resolve().parents[1]
ENVS = "mustard_pose1,sugar_pose2"
SMOKE = ["--budget", "smoke", "--tables", "main_table", "--exps", "ours", "--seeds", "0"]


def _main(args, tmp_path):
    out, err = io.StringIO(), io.StringIO()
    old = sys.stderr
    sys.stderr = err
    try:
        rc = matrix.main([*args, "--results", str(tmp_path / "results"), "--runs-dir", str(tmp_path / "runs")], out=out)
    finally:
        sys.stderr = old
    return rc, out.getvalue(), err.getvalue()


# --------------------------------------------------------------------------------------------- stale detection
CURRENT = dict(budget="cpu", config_hash="a" * 16, reference_hash="b" * 16, reference_version=3,
               training_version=TRAINING_VERSION, task="mustard_pose1")


def _metrics(**changes):
    m = {"status": "ok", "env": "mustard_pose1", "budget": "cpu", "config_hash": "a" * 16, "reference_hash": "b" * 16,
         "reference_version": 3, "training_version": TRAINING_VERSION}
    m.update(changes)
    return {k: v for k, v in m.items() if v is not None}


def test_a_current_result_is_not_stale():
    assert matrix.stale_reasons(_metrics(), **CURRENT) == []


def test_stale_by_config_hash_names_the_keys_that_differ():
    old = {"algo": {"gamma": 0.99, "lr": 3e-4}, "seed": 0, "results_dir": "x"}
    new = {"algo": {"gamma": 0.8, "lr": 3e-4, "collector": "sync"}, "seed": 0}
    why = matrix.stale_reasons(_metrics(config_hash="c" * 16), **CURRENT, old_config=old, new_config=new)
    assert len(why) == 1 and why[0].startswith(f"config {'c' * 16}, now {'a' * 16}")
    assert "algo.gamma 0.99 -> 0.8" in why[0] and "algo.collector (absent) -> sync" in why[0]
    assert "results_dir" not in why[0]  # paths are outside the hash: never a difference
    assert matrix.stale_reasons(_metrics(budget="cpu_1m", config_hash="c" * 16), **CURRENT)[0] == \
        "budget cpu_1m, this matrix cpu"


def test_stale_by_reference_hash_or_version():
    why = matrix.stale_reasons(_metrics(reference_hash="d" * 16), **CURRENT)
    assert len(why) == 1 and why[0].startswith("reference ") and why[0].endswith(f"({'b' * 8})")
    why = matrix.stale_reasons(_metrics(reference_version=2), **CURRENT)
    assert why == ["reference version 2, now 3"]
    # a result without a reference hash was made with its task's version-1 reference (as the tables read it)
    from adadex.analysis.reference_labels import effective_reference_hash

    v1 = effective_reference_hash(None, "mustard_pose1")
    assert v1 and matrix.stale_reasons(_metrics(reference_hash=None), **{**CURRENT, "reference_hash": v1}) == []
    assert "reference v1" in matrix.stale_reasons(_metrics(reference_hash=None), **CURRENT)[0]


def test_stale_by_training_version():
    why = matrix.stale_reasons(_metrics(training_version=None), **CURRENT)
    assert why == [f"training version 0 (recorded before training_version existed), now {TRAINING_VERSION}"]
    why = matrix.stale_reasons(_metrics(training_version=TRAINING_VERSION + 1), **CURRENT)
    assert why == [f"training version {TRAINING_VERSION + 1}, now {TRAINING_VERSION}"]


# --------------------------------------------------------------------------------------------- bad input
@pytest.mark.parametrize("args, needle", [
    (["--tables", "main_tabel"], "unknown table 'main_tabel'; known: "),
    (["--envs", "mustard_pose9"], "unknown env mustard_pose9 (not in the grid of main_table"),
    (["--exps", "nope"], "unknown exp nope"),
    (["--hours", "two"], "HOURS must be a positive number, got 'two'"),
    (["--hours", "-1"], "HOURS must be a positive number"),
    (["--jobs", "0"], "JOBS must be a positive whole number"),
    (["--budget", "huge"], "unknown budget 'huge'"),
    (["--seeds", "x"], "SEEDS must be whole numbers"),
])
def test_bad_input_is_one_line(tmp_path, args, needle):
    rc, out, err = _main(["--plan", "--tables", "main_table", *args], tmp_path)
    assert rc == 2 and out == "" and err.count("\n") == 1 and err.startswith("make matrix: ") and needle in err, err
    assert not (tmp_path / "results").exists()


def test_a_dirty_tree_is_refused_before_anything_runs(monkeypatch, capsys):
    monkeypatch.setattr(matrix.cli, "git_commit", lambda: "0" * 40 + "-dirty")
    monkeypatch.setattr(matrix.cli, "build_plan", lambda *a, **k: pytest.fail("planned on a dirty tree"))
    rc = matrix.main(["--tables", "main_table", "--results", str(ROOT / "results")])
    err = capsys.readouterr().err
    assert rc == 2 and err.count("\n") == 1 and "uncommitted changes" in err and "provenance" in err


# --------------------------------------------------------------------------------------------- the plan
def test_plan_lists_missing_cells_with_an_unknown_estimate_then_a_measured_one(tmp_path):
    rc, out, _ = _main(["--plan", *SMOKE, "--envs", ENVS], tmp_path)
    assert rc == 0
    lines = out.splitlines()
    assert [ln.split()[:2] for ln in lines if ln.startswith("  ")] == [
        ["missing", "main_table/ours/mustard_pose1/seed_0"], ["missing", "main_table/ours/sugar_pose2/seed_0"]]
    assert "192 steps, unknown: no result" in out
    assert any(ln.startswith("main_table (") and "2 cells, 0 present, 2 missing, 0 stale" in ln for ln in lines)
    assert lines[-1].startswith("total: 2 cells, 0 present, 2 missing, 0 stale; to run: 2 cells, 384 steps; time unknown")
    assert not (tmp_path / "results").exists()  # a plan writes nothing
    (tmp_path / "runs").mkdir()
    (tmp_path / "runs" / ".frames_per_s.json").write_text(json.dumps({"ppo/mustard_pose1/1envs/32": 19.2}))
    rc, out, _ = _main(["--plan", *SMOKE, "--envs", ENVS], tmp_path)
    assert "main_table/ours/mustard_pose1/seed_0  192 steps, 10 s: no result" in out
    assert "main_table/ours/sugar_pose2/seed_0  192 steps, 10 s: no result" in out  # project choice: other envs' pace
    assert "20 s of run time at the measured pace (some from other envs' pace)" in out and "JOBS=2" in out
    assert "estimate source: frames/s of the last finished run of each kind here" in out


def test_cells_run_in_seed_major_order_and_filters_apply(tmp_path):
    plan = matrix.build_plan(["curriculum_figure"], "smoke", tmp_path / "results", tmp_path / "runs",
                             envs=["sugar_pose1"], exps=["zeta_0.5", "direct"], seeds=["0", "1"])
    assert [(c.exp, c.seed) for c in plan.cells] == [("zeta_0.5", 0), ("direct", 0), ("zeta_0.5", 1), ("direct", 1)]
    c = plan.cells[0]
    assert c.overrides[:5] == ["+exp=zeta_0.5", "env=sugar_pose1", "seed=0", "+sweep=curriculum_figure", "budget=smoke"]
    assert c.run_dir.parent == tmp_path / "runs" / "curriculum_figure" / "zeta_0.5" / "sugar_pose1" / "seed_0"
    assert c.run_dir.name == f"smoke-{c.config_hash[:12]}"
    # the hash at each seed is the hash of the config composed at that seed (what run.py records)
    from hydra import compose, initialize_config_dir

    from adadex.run_identity import CONF_DIR, config_hash

    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        cfg = compose("config", overrides=plan.cells[3].overrides)
        assert config_hash(cfg) == plan.cells[3].config_hash and Path(cfg.run_dir) == plan.cells[3].run_dir


# --------------------------------------------------------------------------------------------- running
@pytest.mark.slow
def test_make_matrix_runs_the_missing_cells_then_nothing(tmp_path):
    """BUDGET=smoke, one exp, two envs, one seed, JOBS=2: both cells run (real run.py), then nothing is missing;
    a result tampered with is then stale and would be replaced."""
    t = time.time()
    rc, out, err = _main([*SMOKE, "--envs", ENVS, "--jobs", "2", "--hours", "0.2"], tmp_path)
    assert rc == 0, out + err
    started = [ln for ln in out.splitlines() if ln.startswith("[matrix] started")]
    finished = [ln for ln in out.splitlines() if ln.startswith("[matrix] finished")]
    assert len(started) == 2 and len(finished) == 2, out
    assert "2 finished, 0 failed, 0 stopped by the clock" in out
    for env in ENVS.split(","):
        m = json.loads((tmp_path / "results" / "main_table" / "ours" / env / "seed_0" / "metrics.json").read_text())
        assert m["status"] == "ok" and m["budget"] == "smoke" and m["training_version"] == TRAINING_VERSION
        assert (tmp_path / "runs" / "matrix_logs" / "main_table" / "ours" / env / "seed_0.log").is_file()
    assert time.time() - t < 300
    rc, out, _ = _main([*SMOKE, "--envs", ENVS, "--jobs", "2"], tmp_path)
    assert rc == 0 and "[matrix] started" not in out
    assert "total: 2 cells, 2 present, 0 missing, 0 stale" in out and "nothing to run" in out
    # a result made under another config / training version is stale, and its rerun replaces it
    for env, change in (("mustard_pose1", {"config_hash": "0" * 16}), ("sugar_pose2", {"training_version": None})):
        p = tmp_path / "results" / "main_table" / "ours" / env / "seed_0" / "metrics.json"
        m = {**json.loads(p.read_text()), **change}
        p.write_text(json.dumps({k: v for k, v in m.items() if v is not None}))
    rc, out, _ = _main(["--plan", *SMOKE, "--envs", ENVS], tmp_path)
    assert "stale   main_table/ours/mustard_pose1/seed_0  0 steps, " in out and f"config {'0' * 16}, now " in out
    assert "stale   main_table/ours/sugar_pose2/seed_0" in out and "training version 0 (recorded before" in out
    assert "its finished checkpoint is the stale run's: starts over" in out  # same config, other code: from scratch
    assert "resumes at 192 steps" in out  # the finished checkpoint of the config now (another's result was there)
    plan = matrix.build_plan(["main_table"], "smoke", tmp_path / "results", tmp_path / "runs", envs=ENVS.split(","),
                             exps=["ours"], seeds=["0"])
    assert [("overwrite=true" in c.command(), "resume=false" in c.command()) for c in plan.cells] == [
        (True, False), (True, True)]


def _fake_plan(tmp_path, n=2):
    cells = [matrix.Cell(table="main_table", sweep="main_table", exp="ours", env=f"env{i}", seed=0, overrides=[],
                         config_hash="0" * 16, steps=1000, pace_key=f"ppo/env{i}/1envs/32", algo="ppo",
                         checkpoint_every=100, run_dir=tmp_path / "runs" / f"r{i}") for i in range(n)]
    return matrix.Plan(budget="smoke", tables=["main_table"], cells=cells, results_dir=tmp_path / "results",
                       runs_dir=tmp_path / "runs", paces={})


SLEEPER = ("import signal, sys, time\n"
           "signal.signal(signal.SIGINT, lambda *a: (print('[run] interrupted: resumes', flush=True), sys.exit(130)))\n"
           "print('ready', flush=True)\n"
           "time.sleep(120)\n")


def test_the_clock_stops_running_cells_with_sigint(tmp_path):
    plan = _fake_plan(tmp_path, 3)
    out = io.StringIO()
    t = time.time()
    rc = matrix.run_plan(plan, hours=3 / 3600, jobs=2, command=lambda c: [sys.executable, "-c", SLEEPER], out=out)
    text = out.getvalue()
    assert rc == 0 and time.time() - t < 30, text
    assert text.count("[matrix] started") == 2 and text.count("[matrix] interrupted") == 2, text
    assert "(exit 130): [run] interrupted: resumes" in text  # run.py's own line: where it resumes
    assert "0 finished, 0 failed, 2 stopped by the clock (they resume next time), 1 not started" in text


def test_a_failed_cell_is_reported_and_not_retried(tmp_path):
    plan = _fake_plan(tmp_path, 2)
    calls = []

    def command(c):
        calls.append(c.name)
        return [sys.executable, "-c", "print('[run] FAILED x: RuntimeError: boom'); raise SystemExit(1)"]

    out = io.StringIO()
    rc = matrix.run_plan(plan, hours=1.0, jobs=1, command=command, out=out)
    text = out.getvalue()
    assert rc == 1 and calls == ["main_table/ours/env0/seed_0", "main_table/ours/env1/seed_0"], text
    assert text.count("[matrix] FAILED") == 2 and "RuntimeError: boom" in text and "(exit 1)" in text
    assert "0 finished, 2 failed" in text


def test_a_cell_whose_estimate_does_not_fit_waits_for_the_next_sitting(tmp_path):
    plan = _fake_plan(tmp_path, 2)
    plan.paces = {"ppo/env0/1envs/32": 1.0, "ppo/env1/1envs/32": 1e6}  # env0: 1000 s, more than the 60 s left
    (tmp_path / "runs").mkdir(parents=True)
    (tmp_path / "runs" / ".frames_per_s.json").write_text(json.dumps(plan.paces))
    out = io.StringIO()
    rc = matrix.run_plan(plan, hours=60 / 3600, jobs=2, command=lambda c: [sys.executable, "-c", "pass"], out=out)
    text = out.getvalue()
    assert rc == 0 and "started main_table/ours/env1/seed_0" in text and "started main_table/ours/env0" not in text, text
    assert "1 finished, 0 failed, 0 stopped by the clock (they resume next time), 1 not started" in text


def test_a_new_training_version_gets_its_own_run_folder(hydra_ctx, monkeypatch):
    """From TRAINING_VERSION 2 on a checkpoint of an older version is not resumed: the run folder names it."""
    from hydra import compose

    import adadex.run_identity as identity

    cfg = compose("config", overrides=["+exp=ours", "env=mustard_pose1", "budget=smoke"])
    assert identity.run_key(cfg) == f"smoke-{identity.config_hash(cfg)[:12]}"  # version 1: the folders runs have today
    monkeypatch.setattr(identity, "TRAINING_VERSION", 2)
    assert identity.run_key(cfg) == f"smoke-{identity.config_hash(cfg)[:12]}-t2"
