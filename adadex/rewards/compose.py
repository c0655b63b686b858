"""`build_reward(cfg, reference, num_envs, device, horizon) -> GraspReward` (docs/rewards.md)."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import asdict

import numpy as np
import torch

from adadex.geometry import pose_relative_torch
from adadex.rewards.config import RewardConfig
from adadex.rewards.contact import grasp_gate
from adadex.rewards.height import height_reward
from adadex.rewards.trajectory_following import TrajectoryFollowing, as_index
from adadex.rewards.trajectory_mapping import TrajectoryMapping

# Every key is present in every `compute` result (zeros where a term is off), whatever cfg.kind is.
# total == traj + contact + height exactly; the rest are diagnostics.
TERM_KEYS: tuple[str, ...] = (
    "traj",  # following: R_t; mapping: map_hand + map_obj
    "contact",  # following: R_c (standalone part); mapping: map_contact
    "height",  # following: R_c * R_h (or contact_reward * R_h without the gate); mapping: map_lift
    "k_max",  # this step's k_max(s_t) over the used reference frames, -1 when none matched
    "best_k",  # best k_max so far this episode, -1 when none
    "demo_progress",  # best_k / (T_used - 1), 0 when nothing matched
    "grasp",  # 1 where thumb + >= contact_min_other other fingers touch
    "r_h",  # R_h before the contact gate (following), 0 for mapping
    "map_hand",
    "map_contact",
    "map_obj",
    "map_lift",
    "map_frame",  # progress-chosen reference frame k (mapping), 0 for following
    "map_stage",  # 0 pre-grasp, 1 manipulation (mapping), 0 for following
)


def _as_config(cfg) -> RewardConfig:
    if isinstance(cfg, RewardConfig):
        return cfg
    if isinstance(cfg, Mapping) or hasattr(cfg, "items"):
        return RewardConfig(**{str(k): v for k, v in dict(cfg.items()).items()})
    raise TypeError(f"reward config must be a RewardConfig or a mapping, got {type(cfg).__name__}")


class GraspReward:
    """Dense reward over `num_envs` sub-envs. Call `reset(env_idx)` at sub-env resets and
    `compute(info)` once per env step (the trajectory-following state advances on each call)."""

    def __init__(self, cfg: RewardConfig, reference, num_envs: int, device: str, horizon: int,
                 dtype: torch.dtype = torch.float32):
        self.cfg = _as_config(cfg)
        self.num_envs = int(num_envs)
        self.horizon = int(horizon)
        self.device = torch.device(device)
        self.dtype = dtype
        c = self.cfg

        def t(x) -> torch.Tensor:
            return torch.as_tensor(np.asarray(x), dtype=dtype, device=self.device)

        tips = t(reference.fingertip_rel_obj)
        self.pregrasp_index = int(reference.pregrasp_index)
        self.frames_used = self.pregrasp_index + 1 if c.traj_frames == "pregrasp" else int(tips.shape[0])
        self.follow = TrajectoryFollowing(tips[: self.frames_used], self.num_envs, c.a1, c.a2, c.eta, c.b, c.eps)
        self.mapping = None
        if c.kind == "mapping":
            obj = t(reference.object_pose)
            palm = pose_relative_torch(obj, t(reference.hand_base_pose))
            motion = pose_relative_torch(obj[:1].expand_as(obj), obj)
            self.mapping = TrajectoryMapping(tips, palm, motion, self.pregrasp_index, self.horizon, c)

    def _to(self, device: torch.device) -> None:
        if device != self.device:
            self.device = device
            self.follow.to(device)
            if self.mapping is not None:
                self.mapping.to(device)

    def reset(self, env_idx=None) -> None:
        """Forget the episode state of the given sub-envs (None = all; indices or a bool mask)."""
        self.follow.reset(as_index(env_idx, self.num_envs, self.device))

    @torch.no_grad()
    def compute(self, info: dict) -> tuple[torch.Tensor, dict[str, torch.Tensor]]:
        c = self.cfg
        self._to(info["tip_rel_obj"].device)
        dt = self.dtype
        tr = self.follow.compute(info["tip_rel_obj"])
        zeros = torch.zeros(self.num_envs, dtype=dt, device=self.device)
        gate = grasp_gate(info["contacts"], c.contact_min_other)
        terms = {key: zeros.clone() for key in TERM_KEYS}
        terms["k_max"] = tr["k_max"].to(dt)
        terms["best_k"] = tr["best_k"].to(dt)
        terms["demo_progress"] = tr["demo_progress"].to(dt)
        terms["grasp"] = gate.to(dt)

        if self.mapping is not None:
            m = self.mapping.compute(info)
            for key in ("map_hand", "map_contact", "map_obj", "map_lift", "map_frame", "map_stage"):
                terms[key] = m[key].to(dt)
            terms["traj"] = terms["map_hand"] + terms["map_obj"]
            terms["contact"] = terms["map_contact"]
            terms["height"] = terms["map_lift"]
        else:
            lift = info["obj_lift"].to(dt)
            r_h = height_reward(lift, c.height_scale, c.target_height, c.success_bonus, proportional=c.use_height)
            terms["r_h"] = r_h
            if c.use_traj:
                terms["traj"] = tr["reward"].to(dt)
            if c.use_contact:
                r_c = gate.to(dt) * c.contact_reward
                terms["contact"] = r_c
                terms["height"] = r_c * r_h
            else:  # height paid without the contact gate, at the same scale as when gated
                terms["height"] = c.contact_reward * r_h
        total = terms["traj"] + terms["contact"] + terms["height"]
        return total, terms

    def state_dict(self) -> dict:
        return {"follow": self.follow.state_dict(), "cfg": asdict(self.cfg)}

    def load_state_dict(self, state: dict) -> None:
        self.follow.load_state_dict(state["follow"])


def build_reward(cfg, reference, num_envs: int, device: str, horizon: int) -> GraspReward:
    return GraspReward(_as_config(cfg), reference, num_envs, device, horizon)
