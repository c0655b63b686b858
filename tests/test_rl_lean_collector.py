"""The lean collector (algo.collector=sync) gives TorchRL's Collector's batch bit for bit (issue 30 item 3).

- On the real grasp env (one CPU sub-env, episodes ending inside a batch and across batches): every leaf
  of two consecutive batches is torch.equal to the Collector's, with the same RNG state afterwards.
- A whole smoke training run: the same curve, test results and final parameters as with sync_torchrl.
- Two sub-envs whose episodes end at different steps (a partial reset, as on the GPU sim), on a scripted
  stand-in env: equal to the Collector's batch too.
"""

from __future__ import annotations

import types

import pytest
import torch
from hydra import compose
from tensordict import TensorDict
from torchrl.collectors import Collector

from adadex.rl.lean_collector import LeanCollector, supports
from adadex.rl.policy import FastCollectPolicy, build_policy
from adadex.rl.ppo import seed_everything
from adadex.rl.torchrl_env import ManiSkillTorchRLEnv


def _assert_same(a: TensorDict, b: TensorDict) -> None:
    ka = set(a.keys(include_nested=True, leaves_only=True))
    kb = set(b.keys(include_nested=True, leaves_only=True))
    assert ka == kb, (ka ^ kb)
    assert a.batch_size == b.batch_size
    for k in sorted(ka, key=str):
        x, y = a.get(k), b.get(k)
        assert x.dtype == y.dtype and x.shape == y.shape, (k, x.dtype, y.dtype, x.shape, y.shape)
        assert torch.equal(x, y), k


def _collect(env, policy, frames: int, batches: int, lean: bool, seed: int) -> tuple[list[TensorDict], torch.Tensor]:
    torch.manual_seed(seed)
    env.set_seed(seed)
    if lean:
        c = LeanCollector(env, policy, frames)
    else:
        c = Collector(env, policy, frames_per_batch=frames, total_frames=-1, auto_register_policy_transforms=False)
    it = iter(c)
    out = [next(it).clone() for _ in range(batches)]
    c.shutdown(close_env=False)
    return out, torch.get_rng_state()


def _collectors_agree(env, policy, frames: int, batches: int, seed: int) -> list[TensorDict]:
    """The Collector's and the lean loop's batches from the same seed: equal leaf by leaf, the same RNG state
    after; returns the Collector's batches."""
    ref, rng_ref = _collect(env, policy, frames, batches, lean=False, seed=seed)
    got, rng_got = _collect(env, policy, frames, batches, lean=True, seed=seed)
    for r, g in zip(ref, got):
        _assert_same(r, g)
    assert torch.equal(rng_ref, rng_got)
    return ref


@pytest.fixture(scope="module")
def smoke_cfg(hydra_ctx):
    return compose("config", overrides=["+exp=ours", "env=sugar_pose2", "budget=smoke"])


def test_lean_batches_equal_the_collectors_on_the_grasp_env(smoke_cfg):
    from adadex.algos.ppo import build_env_factory

    env = build_env_factory(smoke_cfg, seed=0)()
    try:
        assert supports(env) and env.horizon == 16
        torch.manual_seed(0)
        actor, _, norm = build_policy(env.observation_spec["observation"].shape[-1], env.action_spec, [32, 32], [16],
                                      init_log_std=-0.5, action_dist="normal")
        norm.update(torch.randn(64, norm.mean.numel()))
        policy = FastCollectPolicy(actor)
        # 40-frame batches of 16-step episodes: episodes end inside a batch and run across batch ends
        ref = _collectors_agree(env, policy, 40, 2, seed=3)
        assert int(ref[1]["next", "done"].sum()) >= 2 and float(ref[0]["info", "ep_len"].abs().sum()) > 0
    finally:
        env.close()


def _train(cfg, collector: str):
    import tempfile

    from omegaconf import OmegaConf

    from adadex.algos.ppo import build_env_factory, build_trainer

    cfg = OmegaConf.merge(cfg, {"algo": {"collector": collector}, "budget": {"checkpoint_every": 64},
                                "eval": {"at_checkpoints": True, "checkpoint_episodes": 1}})
    seed_everything(0)
    env = build_env_factory(cfg, seed=0)()
    try:
        with tempfile.TemporaryDirectory() as tmp:
            tr = build_trainer(cfg, env, tmp, device="cpu")
            res = tr.train(None)
            params = [p.detach().clone() for p in tr.loss.parameters()]
    finally:
        env.close()
    return res, params


def test_smoke_run_identical_with_either_collector(smoke_cfg):
    lean, p_lean = _train(smoke_cfg, "sync")
    lib, p_lib = _train(smoke_cfg, "sync_torchrl")
    timing = {"frames_per_s", "wall_clock_s"}
    assert len(lean.curve) == len(lib.curve) > 0
    for a, b in zip(lean.curve, lib.curve):
        assert {k: v for k, v in a.items() if k not in timing} == {k: v for k, v in b.items() if k not in timing}
    assert [{k: v for k, v in r.items() if "wall" not in k} for r in lean.test_curve] == \
        [{k: v for k, v in r.items() if "wall" not in k} for r in lib.test_curve]
    assert len(lean.test_curve) >= 2  # checkpoints rebuild the collector (new episodes from boundary_seed)
    assert all(torch.equal(a, b) for a, b in zip(p_lean, p_lib))


class _TwoEnvs:
    """Two scripted sub-envs: episode lengths 3 and 5 (then 4, 6, ...), observation = (env, step) + noise of
    the env's own generator, reward = action's first value; partial resets by env_idx as ManiSkill's."""

    num_envs = 2

    def __init__(self) -> None:
        box = types.SimpleNamespace(low=-torch.ones(2).numpy(), high=torch.ones(2).numpy())
        self.single_action_space = box
        self.action_space = types.SimpleNamespace(seed=lambda s: None, low=box.low, high=box.high)
        self.unwrapped = self
        self.gen = torch.Generator().manual_seed(0)
        self.t = torch.zeros(2)
        self.resets = torch.zeros(2)
        self.length = torch.zeros(2)

    def _obs(self):
        return torch.stack([torch.arange(2.0), self.t, torch.rand(2, generator=self.gen)], -1)

    def reset(self, seed=None, options=None):
        idx = torch.arange(2) if not options else torch.as_tensor(options["env_idx"])
        if seed is not None:  # a seeded reset starts the same episodes whatever ran before
            self.gen.manual_seed(int(seed))
            self.resets.zero_()
        self.t[idx] = 0
        self.length[idx] = torch.tensor([3.0, 5.0])[idx] + self.resets[idx]
        self.resets[idx] += 1
        return self._obs(), {}

    def step(self, action):
        self.t += 1
        ended = self.t >= self.length
        info = {"success": (action[:, 0] > 0.5).float(), "demo_progress": self.t / 10, "obj_lift": self.t / 20}
        return self._obs(), action[:, 0].clone(), ended, torch.zeros(2, dtype=torch.bool), info

    def close(self):
        pass


def test_partial_resets_of_two_sub_envs_equal_the_collectors():
    env = ManiSkillTorchRLEnv(_TwoEnvs(), horizon=None, stop_at_success=False)
    torch.manual_seed(0)
    actor, _, _ = build_policy(3, env.action_spec, [8], [8], init_log_std=-0.5, action_dist="normal")
    policy = FastCollectPolicy(actor)
    ref = _collectors_agree(env, policy, 14, 3, seed=5)
    done = torch.cat([r["next", "done"] for r in ref], 1).squeeze(-1)
    assert not torch.equal(done[0], done[1]) and int(done.sum()) >= 4  # the sub-envs reset at different steps


def test_lean_collector_refuses_what_it_cannot_drive():
    with pytest.raises(TypeError, match="in-process ManiSkillTorchRLEnv"):
        LeanCollector(object(), None, 8)
