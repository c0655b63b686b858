"""The fixed agent stays finite: long zero/random rollouts, every task, every actuated joint at both ends."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from adadex.envs import TASKS, make_env, task_object
from adadex.envs.agent import actuated_limits
from adadex.robot import ACTUATED_JOINTS, FINGER_Q1_CAP

LYING = [0.0, 0.0, 0.05, 0.70710678, 0.70710678, 0.0, 0.0]  # bleach on its side (rotated 90 deg about x)


def _ref(envs_common, task: str):
    return envs_common.fk_reference(task, task_object(task), object_pose=LYING if task == "bleach_lying" else None)


def _finite(env) -> bool:
    u = env.unwrapped
    return bool(torch.isfinite(u.agent.robot.get_qpos()).all() and torch.isfinite(u.obj.pose.raw_pose).all())


@pytest.fixture(scope="module")
def long_env(envs_common):
    env = make_env("sugar_pose1", reference=envs_common.fk_reference(), horizon=1000, seed=0)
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
def test_every_task_100_random_steps_finite(task, envs_common):
    env = make_env(task, reference=_ref(envs_common, task), horizon=200, seed=0)
    rng = np.random.default_rng(1)
    for _ in range(100):
        obs, *_ = env.step(rng.uniform(env.action_space.low, env.action_space.high).astype(np.float32))
    assert torch.isfinite(obs).all() and _finite(env)
    env.close()


def test_every_actuated_joint_held_at_both_ends(long_env, envs_common):
    env = long_env
    u = env.unwrapped
    lo, hi = actuated_limits()
    assert all(hi[ACTUATED_JOINTS.index(f"{f}_q1")] == FINGER_Q1_CAP for f in ("index", "middle", "ring", "pinky"))
    rest = torch.tensor(np.r_[envs_common.smooth_path()[0, :7], np.zeros(6)], dtype=torch.float32)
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


def _bang_bang(env, k: int, steps: int) -> float:
    """Scripted policy-like pattern that blew up the shipped hand drives (force limit 50 N m): hold a
    random max-rate arm pattern for 10 steps while the fingers mostly close at max rate, so the arm
    presses the closing fingers into the table. Returns the largest |qvel| seen (inf when NaN)."""
    hi = env.action_space.high
    rng = np.random.default_rng(k)
    env.reset(seed=k)
    vmax = 0.0
    for t in range(steps):
        if t % 10 == 0:
            a = (rng.choice([-1.0, 0.0, 1.0], size=13) * hi).astype(np.float32)
            a[7:] = np.where(rng.random(6) < 0.7, hi[7:] * np.sign(rng.random(6) - 0.2), a[7:])
        obs, *_ = env.step(a)
        v = obs[0, 17:34].abs().max().item()
        vmax = max(vmax, v if np.isfinite(v) else float("inf"))
    return vmax


def _v2_reference():
    """sugar_pose2's version-2 (kinematic) reference, the one these regressions were found and scripted on."""
    from adadex.retarget.build import load_kinematic_reference

    return load_kinematic_reference("sugar_pose2")


def test_fingers_pressed_into_table_stay_finite():
    """Regression (docs/envs.md, "NaN under learned policies"): with HAND_FORCE_LIMIT = 50 and no
    hand-joint armature (as shipped) this
    sequence (k = 19) blows up at step 56 (|qvel| ~ 1e15, NaN a few steps later); with the URDF effort
    (6 N m) it stays finite and calm."""
    env = make_env("sugar_pose2", reference=_v2_reference(), horizon=200, seed=0, nan_policy="terminate")
    vmax = _bang_bang(env, 19, 70)
    assert env.nan_resets == 0 and vmax < 300.0, vmax  # the NanGuard wrapper counts
    env.close()


def test_nan_policy_terminate_counts_and_sanitises(monkeypatch):
    """Under nan_policy="terminate" a blown-up sub-env ends its episode, is counted and flagged in
    info["nan_reset"], gives a finite, bounded observation and reward 0, and is whole after reset.
    The blow-up is produced with the old (unstable) hand force limit."""
    import adadex.envs.agent as agent_mod

    monkeypatch.setattr(agent_mod, "HAND_FORCE_LIMIT", 50.0)  # the shipped, unstable hand drives
    monkeypatch.setattr(agent_mod, "HAND_JOINT_ARMATURE", 0.0)
    env = make_env("sugar_pose2", reference=_v2_reference(), horizon=200, seed=0, nan_policy="terminate")
    hi = env.action_space.high
    rng = np.random.default_rng(19)
    obs, _ = env.reset(seed=19)
    prev = obs
    for t in range(120):
        if t % 10 == 0:
            a = (rng.choice([-1.0, 0.0, 1.0], size=13) * hi).astype(np.float32)
            a[7:] = np.where(rng.random(6) < 0.7, hi[7:] * np.sign(rng.random(6) - 0.2), a[7:])
        obs, rew, term, trunc, info = env.step(a)
        if bool(info["nan_reset"][0]):
            break
        prev = obs
    else:
        pytest.fail("the old force limit no longer blows up this sequence: pick another k")
    assert bool(term[0]) and bool(info["fail"][0]) and not bool(info["success"][0])
    assert env.nan_resets == 1  # counted by the NanGuard wrapper (make_env puts it outermost)
    assert torch.isfinite(obs).all() and torch.equal(obs, prev)  # last good observation
    assert float(rew[0]) == 0.0
    obs, _ = env.reset(seed=3)
    assert torch.isfinite(obs).all() and _finite(env)
    for _ in range(10):
        obs, rew, term, trunc, info = env.step(np.zeros(13, np.float32))
    assert torch.isfinite(obs).all() and obs[0, 17:34].abs().max() < 50 and not bool(info["nan_reset"][0])
    env.close()
