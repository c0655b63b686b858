"""`RewardConfig`: every constant of the dense rewards (see docs/rewards.md for sources).

Sources are marked on each field: [paper] AdaDexGrasp paper, [vividex] ViViDex's public code,
[ours] a project choice (the reason is in the comment and in docs/rewards.md).
Field names are stable: the experiment suite builds Hydra structured configs from this dataclass.
"""

from __future__ import annotations

from dataclasses import dataclass

KINDS = ("following", "mapping")
TRAJ_FRAMES = ("all", "pregrasp")


@dataclass
class RewardConfig:
    # "following": AdaDexGrasp R = R_t + R_c (1 + R_h); "mapping": ViViDex trajectory mapping baseline.
    kind: str = "following"

    # --- ablation switches (kind="following"; Table II) -------------------------------------------
    use_traj: bool = True  # False: R = R_c (1 + R_h)
    use_contact: bool = True  # False: R = R_t + contact_reward * R_h (height ungated, no standalone R_c)
    use_height: bool = True  # False: R_h keeps only the success bonus (no lift-proportional part)

    # --- trajectory following (TR2-style) ---------------------------------------------------------
    a1: float = 1.0  # [paper] weight of fingertip position error (per metre)
    a2: float = 0.03  # [paper] weight of fingertip rotation error (per radian)
    eta: float = 30.0  # [paper] base payment for reaching a further reference frame
    b: float = 0.2  # [paper] extra payment per reference-frame index
    eps: float = 0.04  # [paper] match threshold on dist(s, d_k)
    # [ours] frames searched for k_max: "all" = 0..T-1 (the paper's formula); "pregrasp" = 0..pregrasp_index.
    traj_frames: str = "all"

    # --- contact / height (scales are [ours]; magnitudes vs eta=30 payments, see docs/rewards.md) --
    contact_reward: float = 2.0  # [ours] R_c per step when thumb + >= 2 other fingers touch
    contact_min_other: int = 2  # [paper] fingers besides the thumb needed for R_c
    height_scale: float = 50.0  # [ours] R_h per metre of lift (10 at the 0.20 m target)
    target_height: float = 0.20  # [paper] lift for success; lift is capped here in R_h
    success_bonus: float = 20.0  # [ours] added to R_h when obj_lift >= target_height

    # --- ViViDex trajectory mapping (kind="mapping") ----------------------------------------------
    map_hand_scale: float = 10.0  # [vividex] r_hand = scale * exp(-decay * e_hand)
    map_hand_decay: float = 10.0  # [vividex]
    map_hand_rot_weight: float = 0.1  # [ours] e_hand += w * (palm + mean tip rotation angle) / pi
    map_contact_per_group: float = 0.5  # [vividex] per finger group in contact
    # [paper] "gate": contact_reward when thumb + >= contact_min_other fingers touch (the paper says its ViViDex
    # contact term "follows Sec. III-B"); [vividex] "fingers": map_contact_per_group per finger in contact
    # (max 2.5; every ViViDex result before this default changed used it); [ours] "thumb_other": {thumb}, {any other}
    map_contact_groups: str = "gate"
    map_obj_scale: float = 10.0  # [vividex] r_obj = scale * exp(-decay * (e_pos + rot_w * e_rot / pi))
    map_obj_decay: float = 50.0  # [vividex]
    map_obj_rot_weight: float = 0.1  # [vividex]
    map_lift_bonus: float = 2.5  # [vividex] paid when lifted ...
    map_lift_height: float = 0.05  # [ours] ... at least this much (m) during the manipulation stage
    map_obj_needs_contact: bool = False  # [ours] True: object-motion term only with a finger in contact

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise ValueError(f"RewardConfig.kind must be one of {KINDS}, got {self.kind!r}")
        if self.traj_frames not in TRAJ_FRAMES:
            raise ValueError(f"RewardConfig.traj_frames must be one of {TRAJ_FRAMES}, got {self.traj_frames!r}")
        if self.map_contact_groups not in ("gate", "thumb_other", "fingers"):
            raise ValueError(f"RewardConfig.map_contact_groups must be 'gate', 'thumb_other' or 'fingers', got {self.map_contact_groups!r}")
        if self.eps <= 0:
            raise ValueError(f"RewardConfig.eps must be > 0, got {self.eps}")
        if self.target_height <= 0:
            raise ValueError(f"RewardConfig.target_height must be > 0, got {self.target_height}")
        if not 0 <= self.contact_min_other <= 4:
            raise ValueError(f"RewardConfig.contact_min_other must be in [0, 4], got {self.contact_min_other}")
