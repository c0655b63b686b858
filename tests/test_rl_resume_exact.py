"""Exact resume (sync collector, CPU sim): a run that dies after a checkpoint and is resumed gives the
same curve, test and weights as the uninterrupted run (DESIGN.md section 6; issue 15.6)."""

from __future__ import annotations

import csv
import json
import subprocess
import sys
from pathlib import Path

import pytest
import torch
from warm_python import run_python

from adadex.provenance import resolve_portable

ROOT = Path(__file__).resolve().parents[1]
ENV = "sugar_pose2"
# wall-clock columns differ between any two runs; everything learned or measured must not
TIMING = {"frames_per_s", "wall_clock_s"}
ARGS = ["+exp=ours", f"env={ENV}", "budget=smoke", "budget.total_steps=256", "budget.checkpoint_every=64",
        "logger=none"]


def _run(tmp: Path, *extra: str) -> subprocess.CompletedProcess:
    cmd = [sys.executable, str(ROOT / "run.py"), *ARGS, f"results_dir={tmp}/results", f"runs_dir={tmp}/runs", *extra]
    return run_python(cmd, cwd=ROOT, timeout=600)


def _outputs(tmp: Path) -> tuple[dict, list[dict], dict]:
    d = tmp / "results" / "single" / "ours" / ENV / "seed_0"
    m = json.loads((d / "metrics.json").read_text())
    rows = [{k: v for k, v in r.items() if k not in TIMING} for r in csv.DictReader((d / "curve.csv").open())]
    ckpt = torch.load(resolve_portable(m["run_dir"], tmp / "runs") / "checkpoint.pt", map_location="cpu", weights_only=False)
    return m, rows, ckpt


@pytest.mark.slow
def test_resume_after_a_checkpoint_is_bit_exact(tmp_path):
    """Also: the cut run tests at every checkpoint (eval.at_checkpoints, on the idle training env). Its
    training curve and weights must still be those of the plain run, and the rows tested before the kill
    must survive the resume."""
    full, cut = tmp_path / "full", tmp_path / "cut"
    on = ["eval.at_checkpoints=true", "eval.checkpoint_episodes=1"]
    r = _run(full)
    assert r.returncode == 0, r.stderr[-2000:]
    r = _run(cut, *on, "fail_at_step=128")  # dies right after the checkpoint at 128 (of 256)
    assert r.returncode == 1
    r = _run(cut, *on)
    assert r.returncode == 0, r.stderr[-2000:]
    m_full, rows_full, ck_full = _outputs(full)
    m_cut, rows_cut, ck_cut = _outputs(cut)
    assert m_cut["resumed_from"] == 128 and m_full["resumed_from"] is None
    assert [int(r["step"]) for r in rows_cut] == list(range(32, 257, 32))
    assert rows_cut == rows_full  # every learning column of every row, bit for bit (as printed)
    for k in ("test_success_rate", "test_demo_progress", "test_contact_rate", "test_return", "test_episode_len"):
        assert m_cut[k] == m_full[k], k
    for part in ("actor", "critic", "norm"):
        for name, t in ck_full[part].items():
            assert torch.equal(t, ck_cut[part][name]), f"{part}.{name}"
    assert m_cut["reference_hash"] == m_full["reference_hash"] and m_cut["reference_hash"]
    tc = m_cut["test_curve"]
    assert [r["step"] for r in tc] == [64, 128, 192, 256] and "test_curve" not in m_full
    assert tc[-1]["test_success_rate"] == m_cut["test_success_rate"] and tc[-1]["test_episodes"] == m_cut["test_episodes"]
    assert all(r["test_episodes"] == 1 and r["test_steps"] >= 1 for r in tc[:-1])
    assert m_cut["checkpoint_test_steps"] == sum(r["test_steps"] for r in tc[:-1])
    assert m_cut["total_steps"] == m_full["total_steps"] == 256  # the checkpoint tests train nothing
