"""The fixed agent stays finite: long zero/random rollouts, every task, every actuated joint at both ends."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from test_envs_common import fk_reference, smooth_path

from adadex.envs import TASKS, make_env, task_object
from adadex.envs.agent import actuated_limits
from adadex.robot import ACTUATED_JOINTS, FINGER_Q1_CAP

LYING = [0.0, 0.0, 0.05, 0.70710678, 0.70710678, 0.0, 0.0]  # bleach on its side (rotated 90 deg about x)


def _ref(task: str):
    return fk_reference(task, task_object(task), object_pose=LYING if task == "bleach_lying" else None)


def _finite(env) -> bool:
    u = env.unwrapped
    return bool(torch.isfinite(u.agent.robot.get_qpos()).all() and torch.isfinite(u.obj.pose.raw_pose).all())


@pytest.fixture(scope="module")
def long_env():
    env = make_env("sugar_pose1", reference=fk_reference(), horizon=1000, seed=0)
    yield env
    env.close()


@pytest.mark.parametrize("kind", ["zero", "random"])
def test_1000_steps_finite(long_env, kind):
    env = long_env
    env.reset(seed=1)
    rng = np.random.default_rng(0)
    lo, hi = env.action_space.low, env.action_space.high
    for _ in range(1000):
        a = np.zeros(13, np.float32) if kind == "zero" else rng.uniform(lo, hi).astype(np.float32)
        obs, *_ = env.step(a)
    assert torch.isfinite(obs).all() and _finite(env)


@pytest.mark.parametrize("task", TASKS)
def test_every_task_100_random_steps_finite(task):
    env = make_env(task, reference=_ref(task), horizon=200, seed=0)
    rng = np.random.default_rng(1)
    for _ in range(100):
        obs, *_ = env.step(rng.uniform(env.action_space.low, env.action_space.high).astype(np.float32))
    assert torch.isfinite(obs).all() and _finite(env)
    env.close()


def test_every_actuated_joint_held_at_both_ends(long_env):
    env = long_env
    u = env.unwrapped
    lo, hi = actuated_limits()
    assert all(hi[ACTUATED_JOINTS.index(f"{f}_q1")] == FINGER_Q1_CAP for f in ("index", "middle", "ring", "pinky"))
    rest = torch.tensor(np.r_[smooth_path()[0, :7], np.zeros(6)], dtype=torch.float32)
    for j, name in enumerate(ACTUATED_JOINTS):
        for end in (lo[j], hi[j]):
            env.reset(seed=2)
            target = rest.clone()
            target[j] = float(end)
            u.set_actuated_targets(target[None])
            for _ in range(30):  # 1.5 s: reach the end and hold it
                env.step(np.zeros(13, np.float32))
            assert _finite(env), f"{name} at {end:.3f} went non-finite"
            if j >= 7:  # hand joints are light and reach their ends within the hold
                got = u.agent.robot.get_qpos()[0, u.agent.actuated_in_sapien[j]].item()
                assert abs(got - end) < 0.1, f"{name}: reached {got:.3f}, target {end:.3f}"


def test_delta_targets_clamped_to_range(long_env):
    env = long_env
    u = env.unwrapped
    env.reset(seed=3)
    a = np.asarray(env.action_space.high, np.float32) * 5  # over the bound: clipped per step
    for _ in range(40):
        env.step(a)
    t = u.agent.actuated_targets()[0].numpy()
    lo, hi = actuated_limits()
    assert np.all(t <= hi + 1e-5) and np.all(t >= lo - 1e-5)
    assert _finite(env)
