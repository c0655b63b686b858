"""The batch of TorchRL's `Collector`, collected by a plain loop (`algo.collector=sync`, the default).

TorchRL's Collector steps the env through `EnvBase.step_and_maybe_reset`: a TensorDict for the step, one for
its "next", `step_mdp`, the carrier's update and a per-step clone of about 40 leaves, then one stack per
batch. On one CPU sub-env that bookkeeping cost about as much as the physics (docs/performance.md, "Round 5").
This loop calls the adapter's tensor-level step (`ManiSkillTorchRLEnv.step_tensors` / `reset_tensors`, the
same maths `_step` / `_reset` wrap) and the policy's `FastCollectPolicy.sample`, stacks each value over the
batch's steps once, and builds one TensorDict at the end with the Collector's layout: batch
[sub-envs, steps]; the root holds the step's observation, the policy's outputs, the previous step's "next"
info (zeros after a reset), done / terminated / truncated (false: a finished episode was reset) and
("collector", "traj_ids"); "next" the env's outputs. Same RNG draws in the same order, so the batch is the
Collector's bit for bit (tests/test_rl_lean_collector.py).

Only for an in-process adapter (one CPU sub-env, or one batched GPU env); SerialEnv / ParallelEnv keep
TorchRL's Collector.
"""

from __future__ import annotations

from collections.abc import Iterator

import torch
from tensordict import TensorDict
from torchrl.envs.utils import ExplorationType, set_exploration_type

from adadex.rl.policy import FastCollectPolicy
from adadex.rl.torchrl_env import ManiSkillTorchRLEnv


def supports(env) -> bool:
    """Whether the lean loop can drive `env` (an in-process adapter, not a Serial/ParallelEnv of them)."""
    return isinstance(env, ManiSkillTorchRLEnv)


class LeanCollector:
    """Endless iterator of batches of `frames_per_batch` frames (the trainer stops after its planned batches).

    Like TorchRL's Collector it resets the env once at construction (with the seed the trainer set), then
    carries episodes across batches; a new collector (the trainer builds one after each checkpoint)
    starts new episodes."""

    def __init__(self, env: ManiSkillTorchRLEnv, policy: FastCollectPolicy, frames_per_batch: int) -> None:
        if not supports(env):
            raise TypeError(f"the lean collector drives one in-process ManiSkillTorchRLEnv, got {type(env).__name__}")
        self.env = env
        self.policy = policy
        self.B = int(env.num_envs)
        if frames_per_batch % self.B:
            raise ValueError(f"frames_per_batch {frames_per_batch} is not a multiple of the {self.B} sub-envs")
        self.T = frames_per_batch // self.B
        self.device = env.device
        first = env.reset()  # EnvBase.reset: applies the seed the trainer set (env.set_seed) as the Collector's does
        self._obs = first.get("observation").clone()
        with torch.no_grad():  # TorchRL's Collector runs the policy once on the reset state to learn its output
            policy.sample(self._obs)  # keys; the same draw here keeps the RNG (and every later action) the same
        info_spec = env.observation_spec["info"]
        self._info_shapes = {k: tuple(info_spec[k].shape[1:]) for k in info_spec.keys()}
        self._root_info = {k: torch.zeros(self.B, *s, device=self.device) for k, s in self._info_shapes.items()}
        self._traj_ids = torch.arange(self.B, device=self.device)
        self._next_traj = self.B
        self._copy = self.device.type != "cpu"

    def __iter__(self) -> Iterator[TensorDict]:
        while True:
            yield self.rollout()

    @torch.no_grad()
    def rollout(self) -> TensorDict:
        """One batch. Each step's tensors are kept by reference and stacked once at the end, which costs far less
        than writing ~40 slices per step: the CPU env hands out fresh tensors every step (its fetch buffer, the
        reset observation, the episode statistics' clones; tests/test_rl_lean_collector.py would see any reuse).
        On another device they are copied first (its batched fetch is not covered by that test here)."""
        B, T, dev = self.B, self.T, self.device
        keys = list(self._info_shapes)
        obs, loc, scale, action, log_prob, traj_ids = [], [], [], [], [], []
        nobs, reward, done, terminated, truncated = [], [], [], [], []
        info = {k: [] for k in keys}
        ninfo = {k: [] for k in keys}
        cur = self._obs
        root_info = self._root_info
        with set_exploration_type(ExplorationType.RANDOM):
            for _ in range(T):
                obs.append(cur)
                for k in keys:
                    info[k].append(root_info[k])
                traj_ids.append(self._traj_ids)
                lo, sc, a, lp = self.policy.sample(cur)
                loc.append(lo), scale.append(sc), action.append(a), log_prob.append(lp)
                o, r, d, te, tr, step_info = self.env.step_tensors(a)
                if self._copy:
                    o, r, d, te, tr = o.clone(), r.clone(), d.clone(), te.clone(), tr.clone()
                    step_info = {k: v.clone() for k, v in step_info.items()}
                nobs.append(o), reward.append(r), done.append(d), terminated.append(te), truncated.append(tr)
                for k in keys:
                    ninfo[k].append(step_info[k])
                ended = d.reshape(B)
                if bool(ended.any()):
                    reset_obs = self.env.reset_tensors(ended)
                    keep = ~ended.unsqueeze(-1)
                    cur = torch.where(keep, o, reset_obs)  # a partial reset (GPU) keeps the running sub-envs
                    root_info = {k: torch.where(keep.reshape(B, *([1] * len(s))), step_info[k],
                                                torch.zeros((), device=dev))
                                 for k, s in self._info_shapes.items()}
                    n_new = int(ended.sum())
                    self._traj_ids = self._traj_ids.masked_scatter(
                        ended, torch.arange(self._next_traj, self._next_traj + n_new, device=dev))
                    self._next_traj += n_new
                else:
                    cur = o
                    root_info = step_info
        self._obs = cur.clone()
        self._root_info = {k: v.clone() for k, v in root_info.items()}

        def st(xs: list[torch.Tensor]) -> torch.Tensor:
            return torch.stack(xs, dim=1)  # [B, T, ...]

        no = torch.zeros(B, T, 1, dtype=torch.bool, device=dev)  # the root of a step is never a finished state
        bt = (B, T)
        return TensorDict({
            "observation": st(obs), "loc": st(loc), "scale": st(scale), "action": st(action),
            self.policy.log_prob_key: st(log_prob),
            "done": no, "terminated": no.clone(), "truncated": no.clone(),
            "info": TensorDict({k: st(v) for k, v in info.items()}, batch_size=bt, device=dev),
            "collector": TensorDict({"traj_ids": st(traj_ids)}, batch_size=bt, device=dev),
            "next": TensorDict({
                "observation": st(nobs), "reward": st(reward), "done": st(done), "terminated": st(terminated),
                "truncated": st(truncated), "info": TensorDict({k: st(v) for k, v in ninfo.items()}, batch_size=bt, device=dev),
            }, batch_size=bt, device=dev),
        }, batch_size=bt, device=dev)

    def shutdown(self, close_env: bool = False) -> None:
        if close_env:
            self.env.close()
