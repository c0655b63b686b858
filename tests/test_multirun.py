"""Multiruns (issue 15, item 7): a failed job gives a non-zero exit with every launcher, never shares a
result folder with a good job, and sweeping a plain key never hits another config's checkpoint.

Two-job smoke sweeps: joblib (loky workers), submitit_local (the pickling and job code of the SLURM
launcher; only the scheduler differs) and the basic launcher.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest
from warm_python import run_python

from adadex.provenance import resolve_portable

ROOT = Path(__file__).resolve().parents[1]


def _multirun(args: list[str], tmp_path: Path, timeout: int = 300) -> subprocess.CompletedProcess:
    cmd = [sys.executable, str(ROOT / "run.py"), "-m", "budget=smoke", "logger=none", f"results_dir={tmp_path}/results",
           f"runs_dir={tmp_path}/runs", *args]
    return run_python(cmd, cwd=ROOT, timeout=timeout)


def _seed_dir(tmp_path: Path) -> Path:
    return tmp_path / "results" / "single" / "ours" / "sugar_pose2" / "seed_0"


def _read(path: Path) -> dict:
    return json.loads(path.read_text())


@pytest.mark.slow
def test_joblib_failed_job_exit_code_and_own_result_folder(tmp_path):
    # budget.total_steps=0 fails validation in its worker; the good job must neither hide nor overwrite it
    r = _multirun(["hydra/launcher=joblib", "hydra.launcher.n_jobs=2", "budget.total_steps=0,192"], tmp_path)
    assert r.returncode == 1, r.stderr[-3000:]
    assert "1 of 2 jobs failed" in r.stderr
    bad = _read(_seed_dir(tmp_path) / "budget.total_steps=0" / "metrics.json")
    good = _read(_seed_dir(tmp_path) / "budget.total_steps=192" / "metrics.json")
    assert bad["status"] == "failed" and "budget.total_steps" in bad["error"] and bad["variant"] == "budget.total_steps=0"
    assert good["status"] == "ok" and good["total_steps"] == 192 and good["variant"] == "budget.total_steps=192"
    assert not (_seed_dir(tmp_path) / "metrics.json").exists()  # the plain seed folder is not shared by them


@pytest.mark.slow
def test_submitit_local_sweep_records_the_failed_job(tmp_path):
    # env.control_freq=30 fails when its env is built (30 Hz does not divide the 100 Hz sim): a run that
    # started, recorded as failed by the worker; the exit code comes back through submitit's results
    r = _multirun(["hydra/launcher=submitit_local", "env.control_freq=20,30"], tmp_path)
    assert r.returncode == 1, r.stderr[-3000:]
    assert "1 of 2 jobs failed" in r.stderr
    good = _read(_seed_dir(tmp_path) / "env.control_freq=20" / "metrics.json")
    bad = _read(_seed_dir(tmp_path) / "env.control_freq=30" / "metrics.json")
    assert good["status"] == "ok" and good["total_steps"] == 192
    assert bad["status"] == "failed" and "control_freq 30" in bad["error"]
    assert list((tmp_path / "runs" / "single" / ".submitit").glob("*/*_result.pkl"))  # it went through submitit
    assert good["run_dir"] != bad["run_dir"]


@pytest.mark.slow
def test_plain_key_sweep_gets_one_run_dir_per_config(tmp_path):
    # the sweep that used to stop its second job with ResumeError; -m after the overrides works too
    cmd = [sys.executable, str(ROOT / "run.py"), "budget=smoke", "logger=none", f"results_dir={tmp_path}/results",
           f"runs_dir={tmp_path}/runs", "curriculum.zeta=0.5,0.9", "-m"]
    r = run_python(cmd, cwd=ROOT, timeout=300)
    assert r.returncode == 0, r.stderr[-3000:]
    assert "ResumeError" not in r.stderr
    runs = set()
    for z in ("0.5", "0.9"):
        m = _read(_seed_dir(tmp_path) / f"curriculum.zeta={z}" / "metrics.json")
        assert m["status"] == "ok" and m["resumed_from"] is None
        runs.add(m["run_dir"])
        assert m["run_dir"].startswith("<runs_dir>/")  # a runs_dir outside the repo: recorded portably
        assert (resolve_portable(m["run_dir"], tmp_path / "runs") / "checkpoint.pt").is_file()
    assert len(runs) == 2
