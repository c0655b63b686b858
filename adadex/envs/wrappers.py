"""Gymnasium wrappers around `AdaDexGrasp-v0` (applied by adadex.envs.make_env), so the env class keeps only
ManiSkill's hooks.

- `NanGuard` (always): `info["nan_reset"]` every step, and under the NaN policy "terminate" (docs/envs.md) the
  clean-up of a sub-env whose state went non-finite or blew up. The env's `evaluate()` marks it
  `info["fail"]` (so it is terminated); here its observation row is replaced by its last good one and its
  reward by 0, so nothing non-finite or huge reaches a learner, and it is counted in `nan_resets`. Its next
  reset restores the whole sub-env. Under "raise" the env's `evaluate()` raises first.
- `ResidualActions` (`action_mode="residual"`, beyond the paper, docs/beyond_paper.md): the PD target is the
  reference's joints at this step + residual_scale * action, so a zero action replays the reference.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import torch

ACTION_MODES = ("delta", "residual")  # "delta": the action moves the PD targets (paper)


class ResidualActions(gym.Wrapper):
    """Residual action a -> the delta that moves the PD targets to reference(t) + scale * a (the controller
    then clips it to its per-step bounds, as for any delta action)."""

    def __init__(self, env: gym.Env, scale: float = 1.0, lead: int = 0) -> None:
        super().__init__(env)
        self.scale = float(scale)
        self.lead = int(lead)  # control steps the base target looks ahead (the open-loop replay's PD-lag lead)
        self._bounds: tuple[torch.Tensor, torch.Tensor] | None = None

    def step(self, action):
        if isinstance(action, (torch.Tensor, np.ndarray)):
            action = self.to_delta(action)
        return self.env.step(action)

    def to_delta(self, action) -> torch.Tensor:
        u = self.env.unwrapped
        if self._bounds is None:
            space = u.single_action_space
            self._bounds = tuple(torch.as_tensor(b, dtype=torch.float32, device=u.device) for b in (space.low, space.high))
        a = torch.as_tensor(action, dtype=torch.float32, device=u.device).reshape(u.num_envs, -1)
        a = torch.clamp(torch.nan_to_num(a, nan=0.0), *self._bounds)
        return u.reference_targets(self.lead) + self.scale * a - u.agent.actuated_targets()


class NanGuard(gym.Wrapper):
    """The NaN policy's clean-up and `info["nan_reset"]` ([B] bool, every step; always False under "raise")."""

    def __init__(self, env: gym.Env, policy: str) -> None:
        super().__init__(env)
        self.policy = policy
        self.nan_resets = 0  # sub-env episodes ended by the NaN policy "terminate" (cumulative)
        self._last_good_obs = None

    def reset(self, **kwargs):
        obs, info = self.env.reset(**kwargs)
        self._last_good_obs = obs
        return obs, info

    def step(self, action):
        obs, reward, terminated, truncated, info = self.env.step(action)
        bad = info["fail"]
        info["nan_reset"] = bad
        if self.policy == "terminate" and bool(bad.any()):
            self.nan_resets += int(bad.sum())
            obs = self._sanitize(obs, bad, self._last_good_obs)
            reward = torch.where(bad, torch.zeros_like(reward), torch.nan_to_num(reward, nan=0.0, posinf=0.0, neginf=0.0))
            self.env.unwrapped._last_obs = obs  # ManiSkill keeps it for partial resets to given states
        self._last_good_obs = obs
        return obs, reward, terminated, truncated, info

    @classmethod
    def _sanitize(cls, x, bad: torch.Tensor, prev):
        """x with the `bad` rows replaced by the previous good observation (zeros if none), leaf by leaf."""
        if isinstance(x, dict):
            return {k: cls._sanitize(v, bad, prev.get(k) if isinstance(prev, dict) else None) for k, v in x.items()}
        if not isinstance(x, torch.Tensor) or x.ndim == 0 or x.shape[0] != bad.shape[0]:
            return x
        x = x.clone()
        if isinstance(prev, torch.Tensor) and prev.shape == x.shape and bool(torch.isfinite(prev[bad]).all()):
            x[bad] = prev[bad].to(x.dtype)
        else:
            x[bad] = 0
        return x
