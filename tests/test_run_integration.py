"""Integration: the real run.py (subprocess) with budget=smoke into a temp results_dir."""

from __future__ import annotations

import csv
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from warm_python import run_python

ROOT = Path(__file__).resolve().parents[1]
ALL_EXPS = sorted(p.stem for p in (ROOT / "conf" / "exp").glob("*.yaml"))
# PPO presets self-contained at budget=smoke (the edit search and the residual preset built on its
# result have their own test below)
SEARCH_EXPS = ("demo_edit", "demo_edit_best", "demo_edit_oc")
# PPO presets only: the searches and the edit policy count their own steps (tests/test_beyond_edit.py,
# tests/test_edit_policy.py), and the residual ones need another run's artifact (an edited reference, an edit rule)
EXPS = [e for e in ALL_EXPS if e not in SEARCH_EXPS and not e.startswith(("residual_edit_oc", "edit_policy"))]
REQUIRED = ("exp", "env", "seed", "budget", "total_steps", "test_success_rate", "test_episodes", "wall_clock_s",
            "git_commit", "machine", "versions", "config_hash", "reference_hash")
COLUMNS = ("step", "success_rate", "sigma", "demo_progress", "contact_rate")
ENV = "sugar_pose2"


def _run(args, tmp_path, timeout=600, **kw):
    cmd = [sys.executable, str(ROOT / "run.py"), *args, "budget=smoke", f"results_dir={tmp_path}/results",
           f"runs_dir={tmp_path}/runs", "logger=none"]
    return run_python(cmd, cwd=ROOT, timeout=timeout, **kw)


def _metrics(tmp_path, exp, sweep="single", seed=0, env=ENV, variant=None):
    d = tmp_path / "results" / sweep / exp / env / f"seed_{seed}"
    return json.loads(((d / variant) if variant else d).joinpath("metrics.json").read_text())


def _check_result(tmp_path, exp, sweep="single", seed=0, env=ENV):
    d = tmp_path / "results" / sweep / exp / env / f"seed_{seed}"
    m = json.loads((d / "metrics.json").read_text())
    for k in REQUIRED:
        assert k in m, k
    assert m["status"] == "ok" and m["exp"] == exp and m["env"] == env and m["seed"] == seed
    warm = m.get("warmstart_steps", 0)  # ours_warmstart: the replays before PPO count too
    assert (warm > 0) == exp.endswith("warmstart")
    if "warmstart_episodes" in m:  # PPO runs say whether they were trained from scratch
        assert (m["warmstart_episodes"] > 0) == exp.endswith("warmstart")
    assert m["budget"] == "smoke" and m["total_steps"] == 192 + warm and m["test_episodes"] == 2
    assert 0.0 <= m["test_success_rate"] <= 1.0
    rows = list(csv.DictReader((d / "curve.csv").open()))
    assert rows and all(c in rows[0] for c in COLUMNS)
    assert int(rows[-1]["step"]) == 192 + warm
    assert "nan_resets" in rows[0] and m["test_nan_resets"] == 0
    trace = list(csv.DictReader((d / "episode_trace.csv").open()))  # first test episode, step by step
    assert [int(r["step"]) for r in trace] == list(range(1, len(trace) + 1)) and len(trace) >= 1
    assert all(float(r["fingertip_dist_pregrasp"]) > 0 for r in trace)
    assert not list(d.glob(".*"))  # no temp files left behind
    assert (d / "config.yaml").is_file() and m["reference_hash"]  # the resolved config beside metrics.json
    return m


@pytest.mark.slow
def test_every_preset_multirun(tmp_path):
    r = _run(["-m", f"+exp={','.join(EXPS)}", f"env={ENV}"], tmp_path)
    assert r.returncode == 0, r.stderr[-3000:]
    for exp in EXPS:
        m = _check_result(tmp_path, exp)
        if exp.startswith("ablation"):
            assert m["eval_sigma"] == 0.0 and m["curriculum_mode"] == "fixed"
        else:
            assert m["eval_sigma"] == 1.0
        if exp in ("direct", "vividex"):
            assert m["final_sigma"] == 1.0


@pytest.mark.slow
def test_sweep_reduced_grid_and_failed_job_does_not_stop_others(tmp_path):
    # main_table narrowed to one env / seed (3 jobs) plus a job that fails validation
    r = _run(["-m", "+sweep=main_table", f"env={ENV}", "seed=0,1", "budget.total_steps=192,0"], tmp_path)
    assert r.returncode == 1  # failures are recorded and reported by the exit code ...
    for exp in ("vividex", "vividex_curriculum", "ours"):
        for seed in (0, 1):
            m = _metrics(tmp_path, exp, "main_table", seed, variant="budget.total_steps=192")
            assert m["status"] == "ok"  # ... but every later (and good) job ran: seed 1 of total_steps=192
            bad = _metrics(tmp_path, exp, "main_table", seed, variant="budget.total_steps=0")
            assert bad["status"] == "failed" and "budget.total_steps" in bad["error"]  # kept beside, not overwritten
    assert "config error" in r.stderr


@pytest.mark.slow
def test_make_run_after_another_run_of_the_experiment(tmp_path):
    """Issue 15 item 3 and issue 34 item 6: a smoke run of make run's experiment into another results_dir, then the
    Makefile's `make run` command (read from `make -n run`, smoke-sized through ARGS) with the same runs_dir: no
    ResumeError, two run dirs; the same command again starts fresh (resume=false) and gives the same result."""
    runs, elsewhere, make_res = tmp_path / "runs", tmp_path / "elsewhere", tmp_path / "make_run"
    smoke_sized = [f"runs_dir={runs}", f"results_dir={make_res}", "logger=none", "budget.total_steps=400",
                   "edit_policy.decisions_per_batch=4", "edit_policy.minibatch_size=2", "edit_policy.epochs=1",
                   "edit_policy.test_every=1", "edit_policy.test_episodes=1", "eval.episodes=1",
                   "edit_policy.wide_test_scale=0"]
    dry = subprocess.run(["make", "-n", "run", f"PY={sys.executable}", f"ARGS={' '.join(smoke_sized)}"], cwd=ROOT,
                         capture_output=True, text=True, timeout=60)
    line = next(ln for ln in dry.stdout.splitlines() if " run.py " in ln)
    assert "budget=edit_policy_demo" in line and "resume=false" in line and line.split()[0] == sys.executable
    cmd = line.split()  # no quoting in the recipe or in ARGS above
    exp = next(t for t in cmd if t.startswith("+exp=")).split("=", 1)[1]
    env = next(t for t in cmd if t.startswith("env=")).split("=", 1)[1]
    # first the same experiment at another budget into another results_dir, with the same runs_dir
    other = [t.replace("budget=edit_policy_demo", "budget=smoke") for t in cmd if not t.startswith("results_dir=")]
    r = run_python([*other, f"results_dir={elsewhere}"], cwd=ROOT, timeout=300)
    assert r.returncode == 0, r.stderr[-2000:]
    r = run_python(cmd, cwd=ROOT, timeout=300)
    assert r.returncode == 0, r.stderr[-2000:]
    assert "ResumeError" not in r.stderr
    first = json.loads((elsewhere / "single" / exp / env / "seed_0" / "metrics.json").read_text())
    made = json.loads((make_res / "single" / exp / env / "seed_0" / "metrics.json").read_text())
    assert first["budget"] == "smoke" and made["budget"] == "edit_policy_demo" and made["status"] == "ok"
    assert first["run_dir"] != made["run_dir"] and Path(made["run_dir"]).parent == Path(first["run_dir"]).parent
    assert Path(made["run_dir"]).name.startswith("edit_policy_demo-") and made["resumed_from"] is None
    assert isinstance(made["test_held_rate"], float)  # held to the end of the episode, beside lifted once
    # the same command again: a fresh run (resume=false), the same result
    r = run_python(cmd, cwd=ROOT, timeout=300)
    assert r.returncode == 0, r.stderr[-2000:]
    again = json.loads((make_res / "single" / exp / env / "seed_0" / "metrics.json").read_text())
    assert again["run_dir"] == made["run_dir"] and again["resumed_from"] is None
    for key in ("total_steps", "config_hash", "test_success_rate", "test_held_rate", "test_max_lift"):
        assert again[key] == made[key], key


@pytest.mark.slow
def test_failed_run_keeps_good_result_and_resume(tmp_path):
    # 1) a run that dies at step 64 after a checkpoint at 64: status failed, exit 1, one line
    r = _run(["+exp=ours", f"env={ENV}", "fail_at_step=64"], tmp_path)
    assert r.returncode == 1
    m = _metrics(tmp_path, "ours")
    assert m["status"] == "failed" and "injected failure" in m["error"]
    # 2) resume=auto continues from the checkpoint to the same total_steps
    r = _run(["+exp=ours", f"env={ENV}"], tmp_path)
    assert r.returncode == 0, r.stderr[-2000:]
    m = _check_result(tmp_path, "ours")
    assert m["resumed_from"] == 64
    good = m
    # 3) a later failed rerun does not destroy the good result
    r = _run(["+exp=ours", f"env={ENV}", "resume=false", "fail_at_step=32"], tmp_path)
    assert r.returncode == 1
    assert _metrics(tmp_path, "ours") == good
    d = tmp_path / "results" / "single" / "ours" / ENV / "seed_0"
    assert json.loads((d / "failed.json").read_text())["status"] == "failed"


def test_hydra_run_dir_is_the_run_dir(tmp_path):
    # a hand-set hydra.run.dir holds the checkpoint (it used to go to runs_dir regardless)
    mine = tmp_path / "mine"
    r = _run(["+exp=ours", f"env={ENV}", "budget.total_steps=64", f"hydra.run.dir={mine}"], tmp_path)
    assert r.returncode == 0, r.stderr[-2000:]
    m = _metrics(tmp_path, "ours")
    assert m["run_dir"] == str(mine) and (mine / "checkpoint.pt").is_file() and (mine / "config.yaml").is_file()
    assert not list((tmp_path / "runs").rglob("checkpoint.pt"))


@pytest.mark.slow
def test_async_collector_run_fail_and_resume(tmp_path):
    # algo.collector=async: the env steps in a TorchRL AsyncCollector worker; a failure shuts it down,
    # and the rerun resumes from the learner's checkpoint (not exact for async: see docs/performance.md)
    r = _run(["+exp=ours", f"env={ENV}", "algo.collector=async", "fail_at_step=64"], tmp_path)
    assert r.returncode == 1 and _metrics(tmp_path, "ours")["status"] == "failed"
    r = _run(["+exp=ours", f"env={ENV}", "algo.collector=async"], tmp_path)
    assert r.returncode == 0, r.stderr[-2000:]
    m = _check_result(tmp_path, "ours")
    assert m["resumed_from"] == 64


@pytest.mark.slow
def test_sigkill_mid_run_then_resume(tmp_path):
    args = ["+exp=ours", f"env={ENV}", "budget.total_steps=1024", "budget.checkpoint_every=64"]
    cmd = [sys.executable, str(ROOT / "run.py"), *args, "budget=smoke", f"results_dir={tmp_path}/results",
           f"runs_dir={tmp_path}/runs", "logger=none"]
    seed_dir = tmp_path / "runs" / "single" / "ours" / ENV / "seed_0"  # checkpoints: seed_0/<budget>-<config hash>/
    p = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    try:
        t0 = time.time()
        while not list(seed_dir.glob("*/checkpoint.pt")) and time.time() - t0 < 240 and p.poll() is None:
            time.sleep(0.2)
        time.sleep(0.5)
        assert p.poll() is None, "run finished before it could be killed"
        os.killpg(p.pid, signal.SIGKILL)
        p.wait(timeout=30)
    finally:
        if p.poll() is None:
            os.killpg(p.pid, signal.SIGKILL)
    assert not (tmp_path / "results" / "single" / "ours" / ENV / "seed_0" / "metrics.json").exists()
    r = run_python(cmd, cwd=ROOT, timeout=600)
    assert r.returncode == 0, r.stderr[-2000:]
    m = _metrics(tmp_path, "ours")
    assert m["status"] == "ok" and m["total_steps"] == 1024
    assert m["resumed_from"] is not None and 0 < m["resumed_from"] < 1024
    rows = list(csv.DictReader((tmp_path / "results" / "single" / "ours" / ENV / "seed_0" / "curve.csv").open()))
    assert [int(r["step"]) for r in rows] == list(range(32, 1025, 32))
    # exact resume: the same rows as an uninterrupted run of the same config (timing columns aside)
    full = tmp_path / "full"
    r = run_python([*cmd[:-3], f"results_dir={full}/results", f"runs_dir={full}/runs", "logger=none"], cwd=ROOT,
                   timeout=600)
    assert r.returncode == 0, r.stderr[-2000:]
    want = list(csv.DictReader((full / "results" / "single" / "ours" / ENV / "seed_0" / "curve.csv").open()))
    timing = ("frames_per_s", "wall_clock_s")
    assert [{k: v for k, v in x.items() if k not in timing} for x in rows] == \
        [{k: v for k, v in x.items() if k not in timing} for x in want]
    assert _metrics(tmp_path, "ours")["test_return"] == json.loads(
        (full / "results" / "single" / "ours" / ENV / "seed_0" / "metrics.json").read_text())["test_return"]


@pytest.mark.gpu
def test_gpu_smoke(tmp_path):
    torch = pytest.importorskip("torch")
    if not torch.cuda.is_available():
        pytest.skip("needs CUDA")
    r = _run(["+exp=ours", f"env={ENV}", "sim=gpu", "budget.num_envs=16"], tmp_path)
    assert r.returncode == 0, r.stderr[-2000:]
    m = _metrics(tmp_path, "ours")
    assert m["status"] == "ok" and m["sim_backend"] == "physx_cuda" and m["total_steps"] == 512  # one batch of 32 x 16


@pytest.mark.slow
def test_edit_search_then_residual_ppo(tmp_path, capsys):
    """+exp=demo_edit_oc (CEM, counted steps, edit recorded), then +exp=residual_edit_oc on its result."""
    r = _run(["+exp=demo_edit_oc", f"env={ENV}", "sweep_name=beyond", "search.population=4", "search.elites=2",
              "search.episodes_per_candidate=1", "search.test_episodes=1"], tmp_path)
    assert r.returncode == 0, r.stderr[-3000:]
    m = _metrics(tmp_path, "demo_edit_oc", sweep="beyond")
    for k in REQUIRED:
        assert k in m, k
    assert m["status"] == "ok" and m["algo"] == "edit_search" and m["eval_sigma"] == 1.0
    assert m["total_steps"] >= 192 and m["test_episodes"] == 2 and set(m["edit"]) >= {"approach", "squeeze"}
    d = tmp_path / "results" / "beyond" / "demo_edit_oc" / ENV / "seed_0"
    rows = list(csv.DictReader((d / "curve.csv").open()))
    assert rows and int(rows[-1]["step"]) == m["total_steps"] and "test_success_rate" in rows[0]
    assert m["horizon"] == 16 and m["control_freq"] == 20
    assert m["select"] == "last" and m["selected_generation"] == m["iterations"] == len(rows)
    # select=last: the held-out tests only watch the search; their steps are recorded, not counted
    assert m["heldout_steps"] > 0 and not m["heldout_steps_counted"] and m["total_steps"] == m["train_steps"]
    assert (d / "config.yaml").is_file() and m["reference_hash"] and m["reference_file"] == "shipped"
    # the search's artifact: its reference with the edit applied, content-hashed, the search in its provenance
    from adadex.retarget.reference import RobotReference

    art = RobotReference.load(d / "edited_reference.npz")
    prov = art.provenance["edit_search"]
    assert art.content_hash() == m["edited_reference_hash"] != m["reference_hash"]
    assert prov["base_reference_hash"] == m["reference_hash"] and prov["total_steps"] == m["total_steps"]
    assert prov["edit"] == m["edit"] and prov["env"] == ENV
    # search.select=best_heldout: the final test uses the generation mean best on the held-out poses
    r = _run(["+exp=demo_edit_best", f"env={ENV}", "sweep_name=beyond", "search.population=4", "search.elites=2",
              "search.episodes_per_candidate=1", "search.test_episodes=2", "budget.total_steps=400"], tmp_path)
    assert r.returncode == 0, r.stderr[-3000:]
    mb = _metrics(tmp_path, "demo_edit_best", sweep="beyond")
    rows_b = list(csv.DictReader((tmp_path / "results" / "beyond" / "demo_edit_best" / ENV / "seed_0" / "curve.csv").open()))
    g = mb["selected_generation"]
    assert mb["select"] == "best_heldout" and 1 <= g <= len(rows_b) == mb["iterations"]
    best = max(float(row["test_success_rate"]) for row in rows_b)
    assert float(rows_b[g - 1]["test_success_rate"]) == best
    assert all(float(row["test_success_rate"]) < best for row in rows_b[g:])  # the latest of ties
    assert mb["edit"]["squeeze"] == pytest.approx(float(rows_b[g - 1]["mean_squeeze"]))
    # best_heldout: the held-out episodes choose the edit, so every one of their steps counts
    assert mb["heldout_steps_counted"] and mb["heldout_steps"] > 0
    assert mb["total_steps"] == mb["train_steps"] + mb["heldout_steps"] == int(rows_b[-1]["step"])
    assert int(rows_b[-1]["train_step"]) == mb["train_steps"] and mb["total_steps"] >= 400
    assert mb["test_cases"] == 1 and mb["selected_on_test_case"]  # sigma 0: one deterministic case
    assert mb["test_distinct_outcomes"] == 1
    db = tmp_path / "results" / "beyond" / "demo_edit_best" / ENV / "seed_0"
    from adadex.algos.edit_search import (
        _main as edit_search_cli,  # in-process: the CLI's logic, not a 2nd import of torch
    )

    assert edit_search_cli(["retest", str(db), "--heldout", "--episodes", "3"]) == 0, capsys.readouterr().err[-2000:]
    mr = json.loads((db / "metrics.json").read_text())
    assert mr["test_episodes"] == 3 and mr["retest"]["heldout"]["generations"] == len(rows_b)
    assert mr["total_steps"] == mr["train_steps"] + mr["heldout_steps"] and mr["retest"]["reference_file"] == "shipped"
    assert mr["retest"]["previous"]["test_episodes"] == mb["test_episodes"] and mr["retest"]["commit"]
    capsys.readouterr()
    assert edit_search_cli(["retest", str(db), "--reference", "v1"]) == 2
    err = capsys.readouterr().err
    assert "was made with" in err and len(err.strip().splitlines()) == 1
    # the retest utility re-runs the final test on held-out seeds and keeps the previous numbers
    assert edit_search_cli(["retest", str(d)]) == 0, capsys.readouterr().err[-2000:]
    m_re = json.loads((d / "metrics.json").read_text())
    assert m_re["retest"]["previous"]["test_success_rate"] == m["test_success_rate"] and m_re["test_episodes"] == 2
    r = _run(["+exp=residual_edit_oc", f"env={ENV}"], tmp_path)
    assert r.returncode == 0, r.stderr[-3000:]
    m2 = _check_result(tmp_path, "residual_edit_oc")
    assert m2["pretrain_steps"] == m["total_steps"] and m2["eval_sigma"] == 1.0
    assert m2["reference_hash"] == m["edited_reference_hash"] and m2["edited_from_reference_hash"] == m["reference_hash"]
    # without the search's artifact the residual preset is refused in one line naming the missing file
    r = _run(["+exp=residual_edit_oc", "env=mustard_pose1"], tmp_path)
    assert r.returncode == 2 and "run the edit search first" in r.stderr and "edited_reference.npz" in r.stderr


def _git(cwd: Path, *args: str) -> str:
    env = {**os.environ, "GIT_AUTHOR_NAME": "t", "GIT_AUTHOR_EMAIL": "t@t", "GIT_COMMITTER_NAME": "t",
           "GIT_COMMITTER_EMAIL": "t@t"}
    return subprocess.run(["git", *args], cwd=cwd, check=True, capture_output=True, text=True, env=env).stdout


@pytest.mark.slow
def test_a_trial_run_then_tables_leave_the_checkout_clean(tmp_path):
    """The README's single-run line with its defaults (no results_dir=, no runs_dir=), in a checkout of this working
    tree whose tables are committed: the run writes only git-ignored folders, and the tables it is followed by read
    the same runs as before it (`git status` stays empty). The tables are the Markdown set (--quick), whose reading
    of results/ is the full set's."""
    repo = tmp_path / "repo"
    for rel in _git(ROOT, "ls-files", "-z").split("\0"):
        src = ROOT / rel
        if rel and src.is_file():  # the working tree's content, so this tests the code as it is now
            (repo / rel).parent.mkdir(parents=True, exist_ok=True)
            (repo / rel).write_bytes(src.read_bytes())
    tables = [sys.executable, "-m", "adadex.analysis.tables", "--results", "results", "--out", "paper_tables/generated",
              "--quick"]
    subprocess.run(tables, cwd=repo, check=True, capture_output=True, timeout=300)
    _git(repo, "init", "-q")
    _git(repo, "add", "-A")
    _git(repo, "commit", "-qm", "before the trial run")
    r = subprocess.run([sys.executable, "run.py", "+exp=ablation_no_contact", "env=mustard_pose1", "budget=smoke",
                        "logger=none"], cwd=repo, capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr[-2000:]
    assert list((repo / "outputs" / "results").rglob("metrics.json")), "the trial run wrote no result"
    subprocess.run(tables, cwd=repo, check=True, capture_output=True, timeout=300)
    assert _git(repo, "status", "--porcelain", "--untracked-files=all") == ""
