"""The protocol's policy executor and the deploy export, end to end on smoke-trained skill checkpoints
(`run.py -m +sweep=skills budget=smoke seed=0` into temp dirs), and the selection-only executor."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import pytest
from warm_python import run_python

from adadex.skills import SkillLibrary, make_selector
from adadex.skills.protocol import make_executor, run_protocol

ROOT = Path(__file__).resolve().parents[1]
LIB = SkillLibrary.load()


@pytest.fixture(scope="module")
def trained(tmp_path_factory) -> Path:
    """runs/ and results/ of the `skills` sweep at budget=smoke, seed 0 (three runs, one process)."""
    tmp = tmp_path_factory.mktemp("skills_sweep")
    cmd = [sys.executable, str(ROOT / "run.py"), "-m", "+sweep=skills", "budget=smoke", "seed=0",
           f"results_dir={tmp}/results", f"runs_dir={tmp}/runs", "logger=none"]
    out = run_python(cmd, cwd=ROOT, timeout=400)
    assert out.returncode == 0, out.stderr[-3000:]
    return tmp


def test_manifest_paths_match_the_skills_sweep(trained):
    # conf/sweep/skills.yaml: sweep_name skills, +exp=ours -> <runs_dir>/skills/ours/<env>/seed_0/checkpoint.pt
    for s in LIB:
        assert (s.checkpoint_path(trained / "runs") / "checkpoint.pt").is_file(), s.name
        assert s.metrics_path(trained / "results").is_file(), s.name
        assert s.recorded_success(trained / "runs", trained / "results") == 0.0
    assert LIB.runs_dir == "runs" and LIB[0].checkpoint_path() == ROOT / "runs" / "skills" / "ours" / "bleach_bottom" / "seed_0"


def _runs_recorded_for(trained: Path, dst: Path, horizon: int) -> Path:
    """A copy of the smoke-trained runs whose checkpoints record `horizon` as their episode length (the plumbing
    below needs the protocol's 80 steps; the smoke training ran 16)."""
    import shutil

    import torch

    shutil.copytree(trained / "runs", dst, symlinks=True)
    for ck in dst.rglob("checkpoint.pt"):
        if ck.is_symlink():
            continue
        st = torch.load(ck, weights_only=False)
        st["policy_spec"]["env"]["horizon"] = horizon
        torch.save(st, ck)
    return dst


@pytest.mark.slow
def test_protocol_policy_executor_cli(trained, tmp_path, skills_fakes):
    cmd = [sys.executable, "-m", "adadex.skills", "protocol", "--backend", "offline", "--executor", "policy",
           "--trials", "1", "--out", str(tmp_path), "--no-images"]
    out = run_python([*cmd, "--runs-dir", str(trained / "runs")], cwd=ROOT, timeout=400)
    err = [ln for ln in out.stderr.splitlines() if ln.startswith("error:")]  # 16-step policies in 80-step episodes
    assert out.returncode == 2 and len(err) == 1 and "trained with horizon 16; asked for horizon 80" in err[0], out.stderr
    runs = _runs_recorded_for(trained, tmp_path / "runs80", 80)
    out = run_python([*cmd, "--runs-dir", str(runs)], cwd=ROOT, timeout=400)
    assert out.returncode == 0, out.stderr[-3000:]
    res = json.loads((tmp_path / "offline" / "selection.json").read_text())
    assert res["executor"] == "policy" and res["policies"] == "trained" and res["budget"] == "trials=1"
    assert set(res["checkpoints"]) == set(LIB.names)  # offline picks all three skills across T1..T5
    for name, c in res["checkpoints"].items():
        assert c["checkpoint"] == str(runs / "skills" / "ours" / name / "seed_0" / "checkpoint.pt")
        assert c["train_task"] == name and c["global_step"] == 192
    for t in res["tasks"].values():
        assert t["trials"] == 1 and isinstance(t["success"], int) and isinstance(t["executed_success"], int)
        assert np.isfinite(t["per_trial"][0]["lift_m"]) and t["per_trial"][0]["max_lift_m"] >= t["per_trial"][0]["lift_m"]
        assert t["executed_success"] <= t["executed_lifted_once"] <= t["trials"]
    # a runs root without the checkpoints: one line
    from adadex.skills import SkillError

    with pytest.raises(SkillError, match="checkpoint not found") as e:
        run_protocol(make_selector("offline"), LIB, make_executor("policy", root=str(tmp_path / "nowhere")), trials=1,
                     env_factory=skills_fakes.fake_factory, tasks=["T1"])
    assert "\n" not in str(e.value)


def test_deploy_export_policy(trained, tmp_path):
    from adadex.deploy.export import export_trajectory, load_trajectory
    from adadex.retarget import load_reference
    from adadex.skills.library import quat_wxyz_to_matrix

    skill = LIB.get("bleach_bottom")
    p7 = np.asarray(load_reference("bleach_bottom").object_pose[0], dtype=np.float64)
    pose = np.eye(4)
    pose[:3, :3] = quat_wxyz_to_matrix(p7[3:])
    pose[:3, 3] = p7[:3] + [0.02, -0.01, 0.0]
    # budget=smoke trains 16-step episodes: the export runs the checkpoint at its own horizon (80 is refused)
    export_trajectory(skill, pose, tmp_path, executor="policy", executor_kwargs={"root": str(trained / "runs")},
                      video=False, horizon=16)
    meta = json.loads((tmp_path / "export.json").read_text())
    assert meta["executor"] == "trained" and meta["steps"] == 16
    assert meta["checkpoint"]["checkpoint"].endswith("skills/ours/bleach_bottom/seed_0/checkpoint.pt")
    assert load_trajectory(tmp_path / "trajectory.npz")["qpos"].shape == (17, 17)
    from adadex.skills import SkillError

    with pytest.raises(SkillError, match="horizon 16; asked for horizon 80"):
        export_trajectory(skill, pose, tmp_path / "h80", executor="policy",
                          executor_kwargs={"root": str(trained / "runs")}, video=False)
    assert not (tmp_path / "h80").exists()


def test_executor_none_selection_only(tmp_path, skills_fakes):
    res = run_protocol(make_selector("offline"), LIB, make_executor("none"), trials=2, env_factory=skills_fakes.fake_factory,
                       out_dir=tmp_path, backend="offline")
    on_disk = json.loads((tmp_path / "offline" / "selection.json").read_text())
    assert on_disk == json.loads(json.dumps(res))
    assert res["executor"] == "none" and res["policies"] == "none" and "selection only" in res["note"]
    for t in res["tasks"].values():
        assert sum(t["selected"].values()) == 2 and t["success"] is None and t["executed_success"] is None
        assert all(p["lifted"] is None and p["success"] is None for p in t["per_trial"])
    assert res["tasks"]["T5"]["selected"]["bleach_lying"] == 2 and res["tasks"]["T5"]["selected_accepted"] == 2

    from adadex.analysis import aggregate as agg

    m = agg.selection_matrix(res)
    assert m["success_pct"].isna().all() and not m["p_pct"].isna().any()
