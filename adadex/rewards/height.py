"""Height reward R_h = height_scale * clamp(lift, 0, target) + success_bonus * [lift >= target]."""

from __future__ import annotations

import torch


def height_reward(
    obj_lift: torch.Tensor, height_scale: float, target_height: float, success_bonus: float, proportional: bool = True
) -> torch.Tensor:
    """obj_lift [B] (m) -> R_h [B]. `proportional=False` (no-height ablation) keeps only the bonus."""
    lifted = (obj_lift >= target_height).to(obj_lift.dtype)
    r = success_bonus * lifted
    if proportional:
        r = r + height_scale * obj_lift.clamp(min=0.0, max=target_height)
    return r
