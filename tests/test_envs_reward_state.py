"""The trajectory reward's episode state is in the observation (env.observe_reward_state), so the reward is
Markov in what the policy sees: R_t pays only for a frame past the best matched one."""

from __future__ import annotations

import pytest
import torch

from adadex.envs import make_env
from adadex.rewards import RewardConfig

TASK = "mustard_pose1"


def _run(fast: bool, steps: int = 12):
    env = make_env(TASK, reward_cfg=RewardConfig(), observe_reward_state=True, fast=fast)
    u = env.unwrapped
    obs, _ = env.reset(seed=3)
    rows = [(obs.reshape(-1).clone(), None)]
    for _ in range(steps):
        obs, _, _, _, info = env.step(torch.zeros(1, 13))
        rows.append((obs.reshape(-1).clone(), float(info["reward_terms/best_k"].reshape(-1)[0])))
    frames = u.reward.follow.num_frames
    env.close()
    return rows, frames


@pytest.fixture(scope="module")
def fast_rows():
    return _run(fast=True)


def test_observation_carries_the_best_matched_frame(fast_rows):
    rows, frames = fast_rows
    assert rows[0][0].shape[-1] == 125 and float(rows[0][0][-1]) == 0.0  # nothing matched at reset
    for (_, best_prev), (obs, _) in zip(rows[1:], rows[2:]):
        # the observation of step t+1 holds the best frame through step t: the state its reward starts from
        assert float(obs[-1]) == pytest.approx((best_prev + 1.0) / frames)
    assert any(float(o[-1]) > 0 for o, _ in rows), "the start matched no reference frame: the test checks nothing"


def test_fast_and_maniskill_observation_paths_agree(fast_rows):
    slow, _ = _run(fast=False)
    for (a, _), (b, _) in zip(fast_rows[0], slow):
        torch.testing.assert_close(a[-1], b[-1])


def test_off_by_default_in_the_bare_env():
    env = make_env(TASK, reward_cfg=RewardConfig())
    obs, _ = env.reset(seed=0)
    assert obs.shape[-1] == 124
    env.close()


def test_sparse_reward_env_tracks_the_same_state(fast_rows):
    """The skill protocol and deployment run the sparse-reward env: its observation carries the same reward
    state as the dense training env's (a tracker with the paper's constants), so a trained policy sees it."""
    env = make_env(TASK, observe_reward_state=True)
    obs, _ = env.reset(seed=3)
    states = [float(obs.reshape(-1)[-1])]
    for _ in range(len(fast_rows[0]) - 1):
        obs = env.step(torch.zeros(1, 13))[0]
        states.append(float(obs.reshape(-1)[-1]))
    env.close()
    assert states == pytest.approx([float(o[-1]) for o, _ in fast_rows[0]])
