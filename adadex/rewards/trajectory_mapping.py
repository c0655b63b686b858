"""ViViDex-style trajectory mapping reward (baseline), batched over sub-envs.

Reference frame by episode progress: k = floor(t / H * (T - 1) + 0.5), t = elapsed_steps, clamped to [0, T-1].
Per-pose error e(x, y) = |x.pos - y.pos| + w_rot * angle(x.rot, y.rot) / pi.
  e_hand  = e(palm, ref palm) + mean_i e(tip_i, ref tip_i)          (all in the object frame)
  r_hand  = hand_scale * exp(-hand_decay * e_hand)
  r_cont  = contact_reward * [thumb + >= 2 fingers touch] (map_contact_groups="gate", the paper's Sec. III-B
            term, default), or per_group * (#finger groups in contact) (ViViDex's public code: "fingers")
  pre-grasp stage (k <= pregrasp_index): r = r_hand + r_cont
  manipulation stage: r = r_hand + r_cont + r_obj + r_lift with
  r_obj   = obj_scale * exp(-obj_decay * (e_obj_pos + obj_rot_w * e_obj_rot / pi)),
            e_obj = error between the object's pose relative to its initial pose and the reference
            object's pose (frame k) relative to its frame 0, both expressed in the initial object frame,
  r_lift  = lift_bonus * [obj_lift >= lift_height].
Stateless: no per-episode memory (reset is a no-op).
"""

from __future__ import annotations

import math

import torch

from adadex.geometry import pose_error_torch, pose_relative_torch


def progress_frame(elapsed_steps: torch.Tensor, horizon: int, num_frames: int) -> torch.Tensor:
    """Reference frame index [B] (long) for elapsed steps t: round(t / H * (T - 1)), halves rounded up."""
    t = elapsed_steps.to(torch.float64)
    k = torch.floor(t / float(horizon) * (num_frames - 1) + 0.5).long()
    return k.clamp(0, num_frames - 1)


class TrajectoryMapping:
    def __init__(
        self,
        ref_tips: torch.Tensor,  # [T,5,7] object frame
        ref_palm: torch.Tensor,  # [T,7] object frame
        ref_obj_motion: torch.Tensor,  # [T,7] object pose k relative to object pose 0
        pregrasp_index: int,
        horizon: int,
        cfg,
    ):
        if horizon < 1:
            raise ValueError(f"horizon must be >= 1, got {horizon}")
        self.ref_tips, self.ref_palm, self.ref_obj_motion = ref_tips, ref_palm, ref_obj_motion
        self.num_frames = int(ref_tips.shape[0])
        self.pregrasp_index = int(pregrasp_index)
        self.horizon = int(horizon)
        self.cfg = cfg

    def to(self, device) -> TrajectoryMapping:
        self.ref_tips = self.ref_tips.to(device)
        self.ref_palm = self.ref_palm.to(device)
        self.ref_obj_motion = self.ref_obj_motion.to(device)
        return self

    def _e(self, a: torch.Tensor, b: torch.Tensor, rot_w: float) -> torch.Tensor:
        pos, ang = pose_error_torch(a, b)
        return pos + rot_w * ang / math.pi

    def compute(self, info: dict) -> dict[str, torch.Tensor]:
        c = self.cfg
        dt = self.ref_tips.dtype
        tips = info["tip_rel_obj"].to(dt)
        palm = info["palm_rel_obj"].to(dt)
        k = progress_frame(info["elapsed_steps"].to(self.ref_tips.device), self.horizon, self.num_frames)
        manip = k > self.pregrasp_index

        e_palm = self._e(palm, self.ref_palm[k], c.map_hand_rot_weight)
        e_tips = self._e(tips, self.ref_tips[k], c.map_hand_rot_weight).mean(dim=1)
        e_hand = e_palm + e_tips
        r_hand = c.map_hand_scale * torch.exp(-c.map_hand_decay * e_hand)

        contacts = info["contacts"].bool()
        if c.map_contact_groups == "gate":  # the paper: "the contact reward follows Sec. III-B"
            gated = contacts[:, 0] & (contacts[:, 1:].sum(dim=1) >= c.contact_min_other)
            r_contact = c.contact_reward * gated.to(dt)
        else:
            if c.map_contact_groups == "fingers":
                groups = contacts.sum(dim=1).to(dt)
            else:  # "thumb_other"
                groups = contacts[:, 0].to(dt) + contacts[:, 1:].any(dim=1).to(dt)
            r_contact = c.map_contact_per_group * groups

        motion = pose_relative_torch(info["obj_init_pose"].to(dt), info["obj_pose"].to(dt))
        e_obj_pos, e_obj_rot = pose_error_torch(motion, self.ref_obj_motion[k])
        r_obj = c.map_obj_scale * torch.exp(-c.map_obj_decay * (e_obj_pos + c.map_obj_rot_weight * e_obj_rot / math.pi))
        gate = manip
        if c.map_obj_needs_contact:
            gate = gate & contacts.any(dim=1)
        r_obj = torch.where(gate, r_obj, torch.zeros_like(r_obj))
        lifted = info["obj_lift"].to(dt) >= c.map_lift_height
        r_lift = torch.where(manip & lifted, torch.full_like(r_obj, c.map_lift_bonus), torch.zeros_like(r_obj))

        return {
            "reward": r_hand + r_contact + r_obj + r_lift,
            "map_hand": r_hand,
            "map_contact": r_contact,
            "map_obj": r_obj,
            "map_lift": r_lift,
            "map_frame": k.to(dt),
            "map_stage": manip.to(dt),
            "map_e_hand": e_hand,
            "map_e_obj_pos": e_obj_pos,
            "map_e_obj_rot": e_obj_rot,
        }
