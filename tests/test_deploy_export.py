import json
import sys

import numpy as np
import pytest
from warm_python import run_python

from adadex.deploy import (
    DeployError,
    export_trajectory,
    load_object_pose,
    load_trajectory,
    matrix_to_pose7,
    replay_trajectory,
)
from adadex.robot import REFERENCE_JOINTS
from adadex.skills import SkillLibrary
from adadex.skills.library import quat_wxyz_to_matrix
from adadex.skills.protocol import ReplayExecutor

LIB = SkillLibrary.load()
# Real env, replaying exported joint positions as targets (measured 0.15 max, ~0 at the end: PD lag only)
ROUND_TRIP_TOL = 0.25  # rad, max |replayed - exported| over all joints and steps
ROUND_TRIP_RMS = 0.06  # rad
# rad, last step. A refined (version-3) reference ends at the success step with the arm still lifting, so the
# last step lags like a moving arm (0.021 rad measured on bleach_bottom), not like a held pose (< 0.02).
ROUND_TRIP_FINAL = 0.03


def _pose(yaw=0.3, xy=(0.02, -0.01), z=0.125):
    m = np.eye(4)
    m[:3, :3] = quat_wxyz_to_matrix([np.cos(yaw / 2), 0, 0, np.sin(yaw / 2)])
    m[:3, 3] = [*xy, z]
    return m


def test_pose_files(tmp_path):
    p = tmp_path / "pose.txt"
    np.savetxt(p, _pose())
    assert np.allclose(load_object_pose(p), _pose())
    np.save(tmp_path / "pose.npy", _pose())
    assert np.allclose(load_object_pose(tmp_path / "pose.npy"), _pose())
    q = matrix_to_pose7(_pose(yaw=0.3))
    assert np.allclose(quat_wxyz_to_matrix(q[3:]), _pose(yaw=0.3)[:3, :3]) and q[0] >= 0


@pytest.mark.parametrize("content, match", [
    ("1 0 0\n0 1 0\n0 0 1\n", "4x4"),
    ("1 0 0 0\n0 1 0 0\n0 0 2 0\n0 0 0 1\n", "not a rotation"),
    ("1 0 0 0\n0 1 0 0\n0 0 -1 0\n0 0 0 1\n", "not a rotation"),
    ("1 0 0 0\n0 1 0 0\n0 0 1 0\n0 0 1 1\n", "last row"),
    ("a b c\n", "cannot read"),
])
def test_bad_pose_one_line(tmp_path, content, match):
    p = tmp_path / "pose.txt"
    p.write_text(content)
    with pytest.raises(DeployError, match=match) as e:
        load_object_pose(p)
    assert "\n" not in str(e.value)


def test_cli_bad_pose(tmp_path):
    p = tmp_path / "pose.txt"
    p.write_text("1 2 3\n")
    out = run_python([sys.executable, "-m", "adadex.deploy", "export", "--skill", "bleach_bottom",
                      "--object-pose", str(p), "--out", str(tmp_path / "o")], timeout=60)
    assert out.returncode == 2 and out.stderr.startswith("error:") and out.stderr.strip().count("\n") == 0


def test_cli_out_that_is_a_file(tmp_path):
    from adadex.deploy.__main__ import main

    f = tmp_path / "taken.txt"
    f.write_text("keep me")
    assert main(["export", "--skill", "bleach_bottom", "--object-pose", str(f), "--out", str(f)]) == 2
    assert f.read_text() == "keep me"


def test_export_round_trip_fake_env(tmp_path, skills_fakes):
    skill = LIB.get("bleach_bottom")
    ex = export_trajectory(skill, _pose(), tmp_path, executor=ReplayExecutor(skills_fakes.fake_reference),
                           env_factory=skills_fakes.fake_factory, video=True)
    csv_t = load_trajectory(tmp_path / "trajectory.csv")
    npz = load_trajectory(tmp_path / "trajectory.npz")
    assert csv_t["qpos"].shape == (81, 17) and np.allclose(csv_t["t"], np.arange(81) / 20.0)
    assert np.allclose(csv_t["qpos"], npz["qpos"], atol=1e-5)
    assert list(npz["joint_names"]) == list(REFERENCE_JOINTS)
    meta = json.loads((tmp_path / "export.json").read_text())
    # x, y as given; z the bottle's rest height at that orientation (0.125 m given, within REST_Z_TOL of it)
    assert np.allclose(npz["obj_pose"][0][:2], _pose()[:2, 3]) and np.allclose(npz["obj_pose"][0][:3], meta["placed_pose7"][:3])
    assert abs(meta["placed_pose7"][2] - 0.125) < 1e-3
    assert meta["executor"] == "reference-replay" and meta["steps"] == 80 and meta["lifted"]
    assert meta["video"] == "rollout.mp4" and (tmp_path / "rollout.mp4").stat().st_size > 0
    # the fake joints lag their targets, so replaying positions as targets reproduces them only approximately
    ro = replay_trajectory(skill, _pose(), npz["qpos"], env_factory=skills_fakes.fake_factory)
    assert ro.qpos.shape == (81, 17)
    assert np.abs(ro.qpos - npz["qpos"]).max() < 0.1
    assert ex.rollout.success


@pytest.mark.slow
def test_export_round_trip_real_env(tmp_path):
    from adadex.envs.tasks import vulkan_device_reason
    from adadex.skills.protocol import default_env_factory

    try:  # a failure to build the env skips only when SAPIEN finds no render device (any other error fails)
        default_env_factory("bleach_bottom", seed=0).close()
    except Exception:
        reason = vulkan_device_reason()
        if reason is not None:
            pytest.skip(f"real env not available: {reason}")
        raise
    skill = LIB.get("bleach_bottom")
    from adadex.skills.protocol import object_pose

    env = default_env_factory("bleach_bottom", seed=0)
    env.unwrapped.set_pose_noise(0.0)
    env.reset(seed=0)
    p7 = object_pose(env)
    env.close()
    m = np.eye(4)
    m[:3, :3] = quat_wxyz_to_matrix(p7[3:])
    m[:3, 3] = p7[:3] + [0.01, -0.01, 0.0]
    export_trajectory(skill, m, tmp_path, executor="replay", video=False)
    traj = load_trajectory(tmp_path / "trajectory.npz")
    # 1) the commanded PD targets replay exactly (deterministic CPU sim)
    ro_t = replay_trajectory(skill, m, np.concatenate([traj["qpos"][:1], traj["targets"]]))
    assert np.abs(ro_t.qpos - traj["qpos"]).max() < 1e-4
    # 2) the joint positions as targets (what a tracking controller gets) lag by one more PD delay
    ro = replay_trajectory(skill, m, traj["qpos"])
    err = np.abs(ro.qpos - traj["qpos"])
    assert err.max() < ROUND_TRIP_TOL, err.max()
    assert np.sqrt((err ** 2).mean()) < ROUND_TRIP_RMS
    assert err[-1].max() < ROUND_TRIP_FINAL
