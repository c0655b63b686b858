"""The pre-approach start (adadex.retarget.preapproach, adadex.envs.start_clearance, conf/start/preapproach.yaml):
the robot starts where no pose of the sigma = 1 range puts the object inside it, and the start check counts
instead of redrawing (0 expected)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import torch

from adadex.envs import make_env
from adadex.envs.registry import TASKS
from adadex.envs.spec import HORIZON
from adadex.envs.start_clearance import DEFAULT_OUT, PREAPPROACH_DIR
from adadex.retarget import load_reference
from adadex.retarget.preapproach import PreApproachSettings, preapproach_steps, prepend_preapproach, stale_reason
from adadex.retarget.reference import ReferenceError, RobotReference
from adadex.run_config import validate

ROOT = Path(__file__).resolve().parents[1]
TASK = "mustard_pose1"
S = PreApproachSettings()


def _shipped(task: str = TASK) -> RobotReference:
    return RobotReference.load(PREAPPROACH_DIR / f"{task}.npz")


def test_the_segment_leads_to_the_demo_start_within_the_speed_limit():
    base, ref = load_reference(TASK), _shipped()
    n = int(round(base.fps / 20)) * S.steps
    assert ref.num_frames == base.num_frames + n and preapproach_steps(ref) == S.steps
    assert np.array_equal(ref.qpos[n:], base.qpos) and ref.pregrasp_index == base.pregrasp_index + n
    assert ref.provenance["closure_index"] == base.provenance["closure_index"] + n
    speed = np.abs(np.diff(ref.qpos[: n + 1, :7], axis=0)).max() * ref.fps
    assert speed <= S.max_arm_speed + 1e-6
    assert np.allclose(ref.qpos[:n, 7:], base.qpos[0, 7:])  # the fingers wait at the demo's first frame
    assert np.allclose(ref.object_pose[:n], base.object_pose[0])
    off = np.asarray(ref.provenance["preapproach"]["offset_m"])
    assert np.linalg.norm(ref.hand_base_pose[0, :3] - (base.hand_base_pose[0, :3] + off)) < 2e-3
    assert np.linalg.norm(off) > 0.03  # mustard_pose1's demo start is inside some poses of the range


def test_bad_segments_are_refused_in_one_line():
    base = load_reference(TASK)
    with pytest.raises(ReferenceError, match="max_arm_speed"):
        prepend_preapproach(base, np.array([0.0, 0.0, 0.4]), PreApproachSettings(steps=2))
    with pytest.raises(ReferenceError, match="has one already"):
        prepend_preapproach(_shipped(), np.zeros(3))


def test_every_shipped_preapproach_is_current_and_as_long_as_the_config_says(hydra_ctx):
    """The v4 files are built on today's shipped references, with the settings' steps, and conf/start/preapproach
    gives the episode those steps on top of the paper's 4 s."""
    from hydra import compose

    for task in TASKS:
        path = PREAPPROACH_DIR / f"{task}.npz"
        assert stale_reason(path, load_reference(task)) is None, task
        assert preapproach_steps(RobotReference.load(path)) == S.steps, task
    cfg = compose("config", overrides=[f"env={TASK}", "start=preapproach"])
    validate(cfg)
    assert cfg.env.reference == "v4" and cfg.env.horizon == HORIZON + S.steps
    assert cfg.env.kwargs.start_check == "count"
    from adadex.envs.spec import CONTROL_FREQ

    assert S.control_freq == CONTROL_FREQ == cfg.env.control_freq


def test_the_committed_report_counts_no_start_inside_the_robot():
    """results/start_clearance/preapproach.json (python -m adadex.envs.start_clearance, 1,000 sigma = 1 poses per
    task through the env's own reset): 0 violations on every task, for the files shipped today, and the open-loop
    replay around the reference's pose holds as often as the reference without the segment."""
    report = json.loads((ROOT / DEFAULT_OUT).read_text())
    rows = {r["task"]: r for r in report["tasks"]}
    assert set(rows) == set(TASKS) and not report["dirty"] and not any(r.get("dirty") for r in rows.values())
    for task, r in rows.items():
        assert r["poses"] >= 1000 and r["violations"] == 0, task
        assert r["reference_hash"] == _shipped(task).content_hash(), f"{task}: the report is older than the file"
        # an open-loop grasp flips at the mm scale, so the +-3 mm grid's held count decides, within 4 of its 25
        assert r["replay"]["grid_held"] >= r["replay_without"]["grid_held"] - 4, task
    held = [sum(r[k]["grid_held"] for r in rows.values()) for k in ("replay", "replay_without")]
    assert held[0] >= held[1] - 5, held  # and over all tasks within 5 of the shipped references' count
    assert sum(r["violations_without"] for r in rows.values()) > 0  # the demo's start did put objects inside


def test_count_mode_keeps_and_counts_and_the_preapproach_start_clears_1000_poses():
    counts = {}
    for name, ref in (("demo", load_reference(TASK)), ("preapproach", _shipped())):
        env = make_env(TASK, reference=ref, start_check="count")
        try:
            u = env.unwrapped
            u.set_pose_noise(1.0)
            env.reset(seed=0)
            for _ in range(999 if name == "preapproach" else 59):
                env.reset()
                assert u.start_redraws == 0
            counts[name] = u.start_violations_total
        finally:
            env.close()
    assert counts["demo"] > 0, "no demo start of 60 overlapped the object: the count mode counts nothing"
    assert counts["preapproach"] == 0
    with pytest.raises(ValueError, match="start_check"):
        make_env(TASK, start_check="maybe")


def test_the_test_protocol_reports_violations():
    from adadex.envs.spec import EnvSpec
    from adadex.rl.evaluate import evaluate
    from adadex.rl.torchrl_env import make_torchrl_env

    env = make_torchrl_env(EnvSpec(TASK, horizon=3, kwargs={"start_check": "count"}), seed=0)
    try:
        shape = env.action_spec.shape
        res = evaluate(env, lambda td: td.set("action", torch.zeros(shape)), episodes=12, sigma=1.0, seed=0)
    finally:
        env.close()
    assert res["test_start_violations"] > 0 and res["test_start_redraws"] == 0


def test_a_report_refreshed_for_one_task_keeps_the_others_with_their_commit(tmp_path):
    from adadex.envs.start_clearance import _kept_rows

    s = PreApproachSettings().as_dict()
    out = tmp_path / "r.json"
    assert _kept_rows(out, {"a"}, s) == []
    out.write_text(json.dumps({"settings": s, "commit": "c0", "dirty": False, "machine": "m",
                               "tasks": [{"task": "a", "violations": 3}, {"task": "b", "violations": 0}]}))
    assert _kept_rows(out, {"a"}, s) == [{"commit": "c0", "dirty": False, "machine": "m", "task": "b", "violations": 0}]
    with pytest.raises(ValueError, match="other pre-approach settings"):
        _kept_rows(out, {"a"}, dict(s, steps=s["steps"] + 1))
