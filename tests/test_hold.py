"""The test protocol's hold (eval.hold_s, issue 35): after the horizon the last command is kept for 2 s and the held
rate is read after it; the hold runs physics (an object that is up only at the horizon falls in it), counts its
steps, and keeps a real grasp."""

from __future__ import annotations

import pytest
import torch

from adadex.envs import make_env
from adadex.envs.replay import replay_reference
from adadex.envs.spec import CONTROL_FREQ, HORIZON, EnvSpec
from adadex.retarget import load_reference
from adadex.rl.evaluate import evaluate
from adadex.rl.torchrl_env import make_torchrl_env

TASK = "mustard_pose1"
HOLD = 2 * CONTROL_FREQ


def test_an_object_up_only_at_the_horizon_falls_in_the_hold():
    env = make_env(TASK)
    try:
        u = env.unwrapped
        env.reset(seed=0)
        pose = u.obj.pose.raw_pose.clone()
        pose[:, 2] += 0.3  # up in the air, nothing holding it
        u._set_object(pose)
        assert bool(u.evaluate()["success"][0])
        assert not bool(u.hold_last_command(HOLD)["success"][0])
        with pytest.raises(ValueError, match="steps"):
            u.hold_last_command(-1)
    finally:
        env.close()


def test_the_reference_grasp_survives_the_hold():
    ref = load_reference(TASK)
    env = make_env(TASK, reference=ref)
    try:
        env.reset(seed=0)
        r = replay_reference(env, ref, HORIZON, full_horizon=True, hold_steps=HOLD)
    finally:
        env.close()
    assert r.held_at_horizon and r.held, r


def test_the_ppo_test_holds_counts_and_refuses_what_it_cannot_hold():
    env = make_torchrl_env(EnvSpec(TASK, horizon=4), seed=0)
    try:
        env.stop_at_success = False
        shape = env.action_spec.shape
        zero = lambda td: td.set("action", torch.zeros(shape))  # noqa: E731
        base = evaluate(env, zero, episodes=3, sigma=0.0, seed=0)
        held = evaluate(env, zero, episodes=3, sigma=0.0, seed=0, hold_s=2.0)
        assert base["test_hold_s"] == 0.0 and "test_held_at_horizon_rate" not in base
        assert held["test_hold_s"] == 2.0 and held["test_hold_steps"] == HOLD
        assert held["test_steps"] == base["test_steps"] + 3 * HOLD
        assert held["test_held_rate"] == 0.0 and held["test_held_at_horizon_rate"] == 0.0
        assert env.hold_steps == 0  # the training env does not hold after a test
        env.stop_at_success = True
        with pytest.raises(ValueError, match="hold_s"):
            evaluate(env, zero, episodes=1, sigma=0.0, seed=0, hold_s=2.0)
    finally:
        env.close()
