"""Trajectory following reward (AdaDexGrasp's TR2-style term), batched over sub-envs.

dist(s, d_k) = sum_i a1 |s_i.pos - d_k,i.pos| + a2 angle(s_i.rot, d_k,i.rot)   (fingertips in the object frame)
k_max(s)     = max{k : dist(s, d_k) < eps}  (-1 when no frame matches)
R_t          = (1 - tanh(dist(s_t, d_kmax))) * (eta + b k_max)  if k_max(s_t) > every earlier k_max of the episode
             = 0 otherwise.
Call `compute` exactly once per env step: it advances the per-episode best index.
"""

from __future__ import annotations

import torch

from adadex.geometry import quat_angle_torch


def trajectory_dist(tips: torch.Tensor, ref_tips: torch.Tensor, a1: float, a2: float) -> torch.Tensor:
    """tips [B,5,7], ref_tips [T,5,7] (both object frame) -> dist [B,T]."""
    s = tips.unsqueeze(1)  # [B,1,5,7]
    d = ref_tips.unsqueeze(0)  # [1,T,5,7]
    pos = (s[..., :3] - d[..., :3]).norm(dim=-1)  # [B,T,5]
    rot = quat_angle_torch(s[..., 3:], d[..., 3:])  # [B,T,5]
    return (a1 * pos + a2 * rot).sum(dim=-1)


def as_index(env_idx, num_envs: int, device) -> torch.Tensor:
    """None -> all envs; bool mask [B] or integer indices -> LongTensor of indices on `device`."""
    if env_idx is None:
        return torch.arange(num_envs, device=device)
    idx = torch.as_tensor(env_idx, device=device)
    if idx.dtype == torch.bool:
        return idx.nonzero(as_tuple=False).flatten()
    return idx.long().flatten()


class TrajectoryFollowing:
    """Per-sub-env episode state: `best_k` [B] (long, -1 = nothing matched yet this episode)."""

    def __init__(self, ref_tips: torch.Tensor, num_envs: int, a1: float, a2: float, eta: float, b: float, eps: float):
        if ref_tips.ndim != 3 or ref_tips.shape[1:] != (5, 7) or ref_tips.shape[0] < 1:
            raise ValueError(f"reference fingertips must have shape [T,5,7], got {list(ref_tips.shape)}")
        self.ref_tips = ref_tips
        self.num_frames = int(ref_tips.shape[0])
        self.a1, self.a2, self.eta, self.b, self.eps = a1, a2, eta, b, eps
        self.num_envs = num_envs
        self.best_k = torch.full((num_envs,), -1, dtype=torch.long, device=ref_tips.device)
        self._ref_pos = ref_tips.unsqueeze(0)[..., :3].contiguous()  # [1,T,5,3] (a subtraction is exact either way)

    def to(self, device) -> TrajectoryFollowing:
        self.ref_tips = self.ref_tips.to(device)
        self.best_k = self.best_k.to(device)
        self._ref_pos = self._ref_pos.to(device)
        return self

    def reset(self, env_idx=None) -> None:
        self.best_k[as_index(env_idx, self.num_envs, self.best_k.device)] = -1

    def demo_progress(self) -> torch.Tensor:
        """best_k / (T_used - 1) in [0, 1]; 0 when nothing matched (a 1-frame reference gives 1 once matched)."""
        matched = (self.best_k >= 0).to(self.ref_tips.dtype)
        if self.num_frames == 1:
            return matched
        return self.best_k.clamp_min(0).to(self.ref_tips.dtype) / (self.num_frames - 1)

    def _no_frame_can_match(self, tips: torch.Tensor) -> bool:
        """True when no frame can match any sub-env: the position part of dist alone, sum_i a1 |pos_i - d_k,i|,
        is >= eps for every frame. It is a lower bound of the computed dist (the same pos values; adding the
        non-negative a2 x angle and summing in the same order can only keep or raise a float sum), so then
        k_max = -1 everywhere and the ~30 quaternion operations over all T x 5 fingertip pairs are skipped.
        With eps = 0.04 m over five fingertips most steps of a policy off its reference are such steps."""
        if self.a1 < 0 or self.a2 < 0:
            return False
        pos = (tips.unsqueeze(1)[..., :3] - self._ref_pos).norm(dim=-1)  # trajectory_dist's pos [B,T,5]
        return not bool(((self.a1 * pos).sum(dim=-1) < self.eps).any())

    def compute(self, tips: torch.Tensor) -> dict[str, torch.Tensor]:
        """tips [B,5,7] -> {"reward", "k_max", "best_k", "demo_progress", "dist_kmax", "advanced"}; updates best_k."""
        tips = tips.to(self.ref_tips.dtype)
        if self._no_frame_can_match(tips):  # the outputs of the full computation below when nothing matches
            no = torch.full((tips.shape[0],), -1, dtype=torch.long, device=tips.device)
            zero = torch.zeros(tips.shape[0], dtype=tips.dtype, device=tips.device)
            return {"reward": zero, "k_max": no, "best_k": self.best_k.clone(), "demo_progress": self.demo_progress(),
                    "dist_kmax": torch.full_like(zero, float("nan")), "advanced": torch.zeros_like(no, dtype=torch.bool)}
        dist = trajectory_dist(tips, self.ref_tips, self.a1, self.a2)  # [B,T]
        frames = torch.arange(self.num_frames, device=dist.device).expand_as(dist)
        k_max = torch.where(dist < self.eps, frames, torch.full_like(frames, -1)).amax(dim=1)  # [B]
        d_k = dist.gather(1, k_max.clamp_min(0).unsqueeze(1)).squeeze(1)
        advanced = k_max > self.best_k
        pay = (1.0 - torch.tanh(d_k)) * (self.eta + self.b * k_max.to(dist.dtype))
        reward = torch.where(advanced, pay, torch.zeros_like(pay))
        self.best_k = torch.maximum(self.best_k, k_max)
        return {
            "reward": reward,
            "k_max": k_max,
            "best_k": self.best_k.clone(),
            "demo_progress": self.demo_progress(),
            "dist_kmax": torch.where(k_max >= 0, d_k, torch.full_like(d_k, float("nan"))),
            "advanced": advanced,
        }

    def state_dict(self) -> dict:
        return {"best_k": self.best_k.clone()}

    def load_state_dict(self, state: dict) -> None:
        self.best_k = state["best_k"].to(self.best_k.device).clone()
