"""Contact reward R_c: paid when the thumb and at least `min_other` other fingers touch the object."""

from __future__ import annotations

import torch


def grasp_gate(contacts: torch.Tensor, min_other: int = 2) -> torch.Tensor:
    """contacts bool [B,5] (thumb, index, middle, ring, pinky) -> bool [B]."""
    contacts = contacts.bool()
    return contacts[:, 0] & (contacts[:, 1:].sum(dim=1) >= min_other)


def contact_reward(contacts: torch.Tensor, scale: float, min_other: int = 2, dtype=torch.float32) -> torch.Tensor:
    """R_c [B] = scale where the gate holds, else 0."""
    return grasp_gate(contacts, min_other).to(dtype) * scale
