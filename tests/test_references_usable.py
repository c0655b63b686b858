"""Issue 14: the shipped demos are grasps and the shipped references fit the action interface.

Demo validity (thumb + >= 2 fingers touching at the grasp, bounded penetration, object rigid with the
hand during the lift), the timing constraints on every shipped reference (per-step change <= 80 % of the
action bound, consecutive frames <= eps / 2 apart in the trajectory-following distance), the wrist
offset's regularisation, and the replay bench's contract on one env.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import pytest

from adadex.demos import DEMO_NAMES, load_demo
from adadex.demos.validation import MAX_PENETRATION, check_grasp

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.parametrize("name", DEMO_NAMES)
def test_shipped_demo_is_a_grasp(name):
    c = check_grasp(load_demo(name))
    assert c.valid, (name, c.problems)
    assert "thumb" in c.touching and len(c.touching) >= 3
    assert 0.0 < c.max_penetration_mm <= 1e3 * MAX_PENETRATION


def test_grasp_check_rejects_a_hand_that_stops_short():
    """The same demo with every keypoint pushed 2 cm away from the object is no grasp."""
    from dataclasses import replace

    d = load_demo("sugar_pose2")
    away = d.keypoints.copy()
    g = d.provenance["grasp_frame"]
    shift = d.wrist[g] - d.object_pose[g, :3]
    shift[2] = 0.0
    away += 0.02 * shift / np.linalg.norm(shift)
    c = check_grasp(replace(d, keypoints=away))
    assert not c.valid and any("thumb" in p or "fingers" in p for p in c.problems)


def test_retarget_speed_limits_match_the_action_bounds():
    from adadex.envs.agent import ARM_DELTA, HAND_DELTA
    from adadex.retarget.build import RetargetSettings

    s = RetargetSettings()
    assert s.max_arm_speed == pytest.approx(0.8 * ARM_DELTA * 20)
    assert s.max_hand_speed == pytest.approx(0.8 * HAND_DELTA * 20)


def test_every_shipped_reference_fits_the_action_interface():
    sys.path.insert(0, str(ROOT / "benchmarks"))
    from bench_replay import reference_checks

    from adadex.envs import TASKS
    from adadex.retarget import load_reference
    from adadex.rewards import RewardConfig

    cfg = RewardConfig()
    for task in TASKS:
        ref = load_reference(task)
        c = reference_checks(ref, 80, 20, cfg)
        assert ref.provenance.get("schedule") == "realtime", task
        assert c["max_delta_over_bound"] <= 0.8 + 1e-3, (task, c)
        assert c["max_consecutive_dist"] <= cfg.eps / 2 + 1e-4, (task, c)


def test_rate_limit_clips_only_where_the_demo_is_too_fast():
    from adadex.retarget.build import RetargetSettings, rate_limit

    s = RetargetSettings()
    q = np.zeros((200, 13))
    q[25:, 0] = 1.0  # a 1 rad jump of one arm joint: 100 frames at 0.8 rad/s and 80 fps
    q[:, 8] = np.linspace(0, 0.1, 200)  # a slow hand motion
    out = rate_limit(q, 80.0, s)
    assert np.max(np.abs(np.diff(out[:, 0]))) <= s.max_arm_speed / 80.0 + 1e-12
    assert out[-1, 0] == pytest.approx(1.0)  # it catches up
    np.testing.assert_allclose(out[:, 8], q[:, 8])  # untouched where slow enough


def test_wrist_offset_is_regularised_toward_the_human_wrist():
    from dataclasses import replace

    from adadex.geometry import quat_to_matrix_np
    from adadex.retarget.build import RetargetSettings, grasp_index
    from adadex.retarget.hand import retarget_hand, solve_wrist_offset, tip_errors, wrist_to_base

    d = load_demo("sugar_pose2")
    s = RetargetSettings()
    R = quat_to_matrix_np(d.wrist_quat)
    g = grasp_index(d, s)
    frames = np.arange(g - 2, g + 1)
    loose, loose_rot = solve_wrist_offset(d.fingertips, d.wrist, R, frames, s.hand, replace(s.wrist_offset, weight=0.005))
    tight, _ = solve_wrist_offset(d.fingertips, d.wrist, R, frames, s.hand, replace(s.wrist_offset, weight=50.0))
    off, _ = solve_wrist_offset(d.fingertips, d.wrist, R, frames, s.hand, replace(s.wrist_offset, enabled=False))
    assert np.linalg.norm(tight) < 0.3 * np.linalg.norm(loose) and np.linalg.norm(loose) > 0.01
    assert np.all(off == 0.0)

    def err(offset, rot=(0.0, 0.0, 0.0)):
        hs = replace(s.hand, base_offset=tuple(offset), base_rot_offset=tuple(rot), wrist_pos_weight=50.0,
                     wrist_rot_weight=1.0)
        h = retarget_hand(d.fingertips[frames], d.wrist[frames], R[frames], hs)
        return float(tip_errors(h.actuated, h.base_pos, h.base_rot, d.fingertips[frames]).sum(axis=1).mean())

    assert err(loose, loose_rot) < err(np.zeros(3))  # the offset lets the smaller hand reach the human fingertips
    p, _ = wrist_to_base(d.wrist[frames], R[frames], replace(s.hand, base_offset=tuple(loose)))
    assert np.allclose(p - d.wrist[frames], np.einsum("tij,j->ti", R[frames], loose))


def test_replay_bench_prints_the_contract_keys(capsys):
    sys.path.insert(0, str(ROOT / "benchmarks"))
    import bench_replay

    assert bench_replay.main(["--tasks", "sugar_pose2", "--sigmas", "0", "--episodes", "1"]) == 0
    line = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    for key in ("bench", "env", "within_eps_frac", "pregrasp_tip_err_sum_mm", "closure_tip_err_sum_mm",
                "max_consecutive_dist", "max_delta_over_bound", "contact_gate_steps", "max_lift_m", "success",
                "tf_return", "reference_hash", "git_commit"):
        assert key in line, key
    assert line["bench"] == "replay" and line["env"] == "sugar_pose2"
    assert line["action_noise"] == 0.0 and 0.0 <= line["demo_progress"] <= 1.0
    assert line["reference_version"] in ("v2 (kinematic)", "v3 (refined)")
    assert 0.0 <= line["within_eps_frac"] <= 1.0
    assert bench_replay.main(["--tasks", "nope"]) == 2


def test_mustard_pose1_kinematic_reference_alone_grasps_and_lifts():
    """The version-2 (kinematic) reference whose open-loop replay lifts (bench replay, issue 14): contact
    gate on during the closure and a 0.20 m lift at sigma = 0."""
    from adadex.envs import make_env
    from adadex.envs.replay import replay_trace
    from adadex.retarget.build import load_kinematic_reference

    ref = load_kinematic_reference("mustard_pose1")
    env = make_env("mustard_pose1", reference=ref)
    env.reset(seed=1000)
    tr = replay_trace(env, ref, 80)
    env.close()
    assert tr.contact_gate().sum() >= 10 and tr.success.any() and tr.max_lift >= 0.2
