"""AdaDexGrasp-v0 task semantics: tasks, reset state, noise, success, info keys, reward hook, replay."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from adadex.envs import TASKS, make_env, reference_schedule
from adadex.envs.grasp_env import NonFiniteStateError
from adadex.objects import OBJECTS
from adadex.robot import ACTUATED_JOINTS, REFERENCE_JOINTS

REPLAY_TIP_TOL = 0.02  # m: mean fingertip distance to the reference's pre-grasp fingertips after replay


@pytest.fixture(scope="module")
def ref(envs_common):
    return envs_common.fk_reference()


@pytest.fixture(scope="module")
def env(ref):
    e = make_env("sugar_pose1", reference=ref, seed=0)
    yield e
    e.close()


def test_tasks_and_unknown_task():
    assert len(TASKS) == 11 and len(set(TASKS)) == 11
    with pytest.raises(ValueError) as ei:
        make_env("teapot_pose1")
    msg = str(ei.value)
    assert "\n" not in msg and "teapot_pose1" in msg and "sugar_pose2" in msg


def test_obs_info_contract(env):
    obs, info = env.reset(seed=0)
    assert obs.shape == (1, env.observation_space.shape[-1]) and torch.isfinite(obs).all()
    assert env.action_space.shape == (13,)
    shapes = {"success": (1,), "obj_lift": (1,), "contacts": (1, 5), "tip_rel_obj": (1, 5, 7), "palm_rel_obj": (1, 7),
              "obj_pose": (1, 7), "obj_init_pose": (1, 7), "elapsed_steps": (1,)}
    for k, s in shapes.items():
        assert tuple(info[k].shape) == s, k
    assert info["success"].dtype == torch.bool and info["contacts"].dtype == torch.bool
    _, _, _, _, info = env.step(np.zeros(13, np.float32))
    assert int(info["elapsed_steps"][0]) == 1


def test_robot_starts_at_reference_frame0(env, ref):
    env.reset(seed=0)
    u = env.unwrapped
    q = u.agent.robot.get_qpos()[0].numpy()
    names = u.agent.sapien_joint_names
    want = {n: ref.qpos[0, REFERENCE_JOINTS.index(n)] for n in names}
    assert max(abs(q[i] - want[n]) for i, n in enumerate(names)) < 1e-4


@pytest.mark.parametrize("task", ["cracker_pose1", "sugar_pose1", "mustard_pose1", "bleach_pose1", "bleach_lying"])
def test_object_rests_on_table(task, envs_common):
    lying = [0.0, 0.0, 0.05, 0.70710678, 0.70710678, 0.0, 0.0]
    r = envs_common.fk_reference(task, task.split("_")[0], object_pose=lying if task == "bleach_lying" else None)
    e = make_env(task, reference=r, seed=0)
    u = e.unwrapped
    p0 = u.obj.pose.raw_pose[0].clone()
    for _ in range(20):
        e.step(np.zeros(13, np.float32))
    p1 = u.obj.pose.raw_pose[0]
    assert (p1[:3] - p0[:3]).norm() < 0.005, f"{task}: moved {(p1[:3] - p0[:3]).norm():.4f} m"
    if task != "bleach_lying":
        assert abs(p0[2].item() - OBJECTS[task.split('_')[0]].extents[2] / 2) < 1e-3
    assert abs(u.obj._bodies[0].mass - OBJECTS[task.split("_")[0]].mass) < 1e-4
    e.close()


def test_success_threshold(env):
    env.reset(seed=0)
    u = env.unwrapped
    init = u.obj_init_pose[0].clone()
    for lift, want in ((0.19, False), (0.2005, True)):
        p = init.clone()
        p[2] += lift
        u.obj.set_pose(p[None])
        info = u.evaluate()
        assert bool(info["success"][0]) is want, lift
        assert abs(info["obj_lift"][0].item() - lift) < 1e-4


def test_pose_noise_bounds(env, ref):
    u = env.unwrapped
    p_ref = torch.tensor(ref.object_pose[0], dtype=torch.float32)
    u.set_pose_noise(0.0)
    env.reset(seed=0)
    assert torch.allclose(u.obj_init_pose[0, :2], p_ref[:2], atol=1e-6)
    offs, yaws = [], []
    for sigma in (1.0, torch.tensor([0.5])):
        s = float(sigma if isinstance(sigma, float) else sigma[0])
        u.set_pose_noise(sigma)
        for k in range(8):
            env.reset(seed=10 + k)
            pose = u.obj_init_pose[0]
            d = (pose[:2] - p_ref[:2]).abs().max().item()
            q = pose[3:]
            yaw = 2 * math.atan2(q[3].item(), q[0].item())
            assert d <= s * 0.05 + 1e-6 and abs(yaw) <= s * math.radians(30) + 1e-5
            offs.append(d)
            yaws.append(abs(yaw))
    assert max(offs) > 0.01 and max(yaws) > math.radians(5)
    with pytest.raises(ValueError):
        u.set_pose_noise(torch.tensor([0.1, 0.2]))
    u.set_pose_noise(0.0)


def test_partial_reset(env):
    env.reset(seed=0)
    u = env.unwrapped
    for _ in range(5):
        env.step(np.full(13, 0.02, np.float32))
    t_before = u.agent.actuated_targets().clone()
    obs, info = env.reset(options={"env_idx": torch.tensor([0])})
    assert int(info["elapsed_steps"][0]) == 0
    assert not torch.allclose(u.agent.actuated_targets(), t_before)
    assert torch.isfinite(obs).all()


def test_nan_guard_names_env_and_step(env):
    env.reset(seed=0)
    u = env.unwrapped
    env.step(np.zeros(13, np.float32))
    u.obj.set_pose(torch.full((1, 7), float("nan")))
    with pytest.raises(NonFiniteStateError) as ei:
        u.evaluate()
    assert "sub-env(s) [0] at step 1" in str(ei.value) and "\n" not in str(ei.value)
    env.reset(seed=0)


def test_dense_reward_hook(ref):
    rewards = pytest.importorskip("adadex.rewards")
    e = make_env("sugar_pose1", reference=ref, reward_cfg=rewards.RewardConfig(), seed=0)
    _, r, _, _, info = e.step(np.zeros(13, np.float32))
    assert r.shape == (1,) and torch.isfinite(r).all()
    assert "demo_progress" in info and any(k.startswith("reward_terms/") for k in info)
    e.reset(seed=1)
    e.close()


def test_open_loop_replay_reaches_pregrasp_tips(env, ref):
    """Reference replayed through the delta action interface: fingertips end near the pre-grasp ones."""
    env.reset(seed=0)
    u = env.unwrapped
    idx = [REFERENCE_JOINTS.index(j) for j in ACTUATED_JOINTS]
    sched = reference_schedule(ref, horizon=80)
    first = int(np.nonzero(sched >= ref.pregrasp_index)[0][0])
    info = None
    for t in range(first + 10):  # reach the pre-grasp frame, then hold it 10 steps (0.5 s)
        k = min(sched[t], ref.pregrasp_index)
        target = torch.tensor(ref.qpos[k, idx], dtype=torch.float32)
        a = (target - u.agent.actuated_targets()[0]).numpy()
        _, _, _, _, info = env.step(np.clip(a, env.action_space.low, env.action_space.high))
    err = (info["tip_rel_obj"][0, :, :3].numpy() - ref.fingertip_rel_obj[ref.pregrasp_index, :, :3])
    mean = np.linalg.norm(err, axis=-1).mean()
    assert mean < REPLAY_TIP_TOL, f"mean fingertip error {mean:.4f} m"
