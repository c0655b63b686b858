"""GraspEnv.set_object_pose: moves the object at rest, resets obj_init_pose and the reward's episode state."""

from __future__ import annotations

import pytest
import torch

from adadex.envs import make_env
from adadex.rewards import RewardConfig


def test_set_object_pose_cpu():
    env = make_env("bleach_bottom", reward_cfg=RewardConfig(), horizon=80, seed=0)
    try:
        u = env.unwrapped
        env.reset(seed=0)
        for _ in range(3):
            env.step(torch.zeros(1, 13))
        calls = []
        orig = u.reward.reset
        u.reward.reset = lambda idx=None: (calls.append(idx), orig(idx))
        p = u.evaluate()["obj_pose"][0].clone()
        p[:2] += torch.tensor([0.03, -0.02])
        u.set_object_pose(p * torch.tensor([1, 1, 1, 2, 2, 2, 2.0]))  # quaternion is normalised
        info = u.evaluate()
        assert torch.allclose(info["obj_pose"][0], p, atol=1e-5)
        assert torch.allclose(info["obj_init_pose"][0], p, atol=1e-6) and float(info["obj_lift"][0]) == 0.0
        assert len(calls) == 1 and calls[0].tolist() == [0]
        assert u.get_obs().shape == (1, 124)
        for _ in range(5):  # at rest: it stays put
            _, _, _, _, info = env.step(torch.zeros(1, 13))
        assert (info["obj_pose"][0, :3] - p[:3]).abs().max() < 5e-3
        u.set_object_pose(p[None], env_idx=torch.tensor([0]))
        for bad in (torch.zeros(3), torch.zeros(1, 7), torch.full((7,), float("nan"))):
            with pytest.raises(ValueError, match="set_object_pose"):
                u.set_object_pose(bad)
        with pytest.raises(ValueError, match="out of range"):
            u.set_object_pose(p, env_idx=[1])
    finally:
        env.close()
