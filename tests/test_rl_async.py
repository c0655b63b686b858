"""algo.collector=async (issue 8): the worker process collects with the learner's weights and sigma.

- The adapter env follows a shared-memory sigma at each reset.
- After `update_policy_weights_`, the worker's batches are acted by the learner's current actor,
  observation normaliser included (loc / scale recomputed in the learner match the stored ones).
- The curriculum sigma written by the learner reaches the worker's env.
"""

from __future__ import annotations

import functools
from pathlib import Path

import pytest
import torch
from hydra import compose, initialize_config_dir

from adadex.config import ConfigError, register_configs
from adadex.envs import EnvSpec
from adadex.rl.ppo import PPOTrainer
from adadex.rl.torchrl_env import make_torchrl_env
from adadex.run_config import reward_config, validate

ROOT = Path(__file__).resolve().parents[1]
TASK = "sugar_pose2"


def _cfg(*overrides):
    register_configs()
    with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base="1.3"):
        return compose("config", overrides=["+exp=ours", f"env={TASK}", "budget=smoke", *overrides])


def _factory(cfg):
    spec = EnvSpec(cfg.env.task, reward=reward_config(cfg), horizon=cfg.env.horizon, control_freq=cfg.env.control_freq)
    return functools.partial(make_torchrl_env, spec, seed=0)


def test_env_follows_shared_sigma():
    cfg = _cfg()
    env = _factory(cfg)()
    try:
        src = torch.zeros(1).share_memory_()
        env.follow_pose_noise(src)
        src.fill_(0.6)
        env.reset()
        assert float(env._env.unwrapped._sigma_value) == pytest.approx(0.6)
        src.fill_(0.2)
        env.reset()
        assert float(env._env.unwrapped._sigma_value) == pytest.approx(0.2)
    finally:
        env.close()


def test_async_config_is_validated():
    validate(_cfg("algo.collector=async"))
    with pytest.raises(ConfigError, match="one of sync, sync_torchrl, async"):
        validate(_cfg("algo.collector=threads"))
    with pytest.raises(ConfigError, match="one sub-env"):
        validate(_cfg("algo.collector=async", "budget.num_envs=2"))


def test_async_worker_acts_with_learner_weights(tmp_path):
    torch.manual_seed(0)
    cfg = _cfg("algo.collector=async")
    factory = _factory(cfg)
    env = factory()
    tr = PPOTrainer(cfg, env, tmp_path, env_factory=factory)
    net = tr.actor.module[0].module
    tr._set_sigma(0.0)
    collector = tr._collector()
    try:
        it = iter(collector)
        first = next(it)
        with torch.no_grad():  # a learner "update": new weights, new normaliser statistics, new log-std
            net.mlp[-1].bias.add_(0.3)
            net.log_std.sub_(1.0)
            tr.norm.update(first["observation"].reshape(-1, first["observation"].shape[-1]) * 2.0 + 1.0)
        tr._set_sigma(1.0)
        collector.update_policy_weights_()
        next(it)  # may be in flight with the old weights
        late = next(it)
        with torch.no_grad():
            loc, scale = net(late["observation"])
            old_loc, _ = net(first["observation"])
        assert torch.allclose(late["loc"], loc, atol=1e-5)
        assert torch.allclose(late["scale"], scale, atol=1e-6)
        assert not torch.allclose(first["loc"], old_loc, atol=1e-3)  # the change was visible
        # sigma 1.0 reached the worker: episodes that start in `late` start elsewhere than at sigma 0
        def starts(batch, first_is_start):
            done = batch["next", "done"].reshape(-1)
            idx = [0] if first_is_start else []
            idx += [i + 1 for i in done[:-1].nonzero().reshape(-1).tolist()]
            return batch["observation"].reshape(done.shape[0], -1)[idx]

        s0, s1 = starts(first, True), starts(late, False)
        assert s0.shape[0] >= 2 and s1.shape[0] >= 1
        assert torch.allclose(s0, s0[:1].expand_as(s0))  # sigma 0: every episode starts at the same state
        assert not torch.allclose(s1, s0[:1].expand_as(s1), atol=1e-3)
    finally:
        collector.shutdown(close_env=True)
        env.close()
