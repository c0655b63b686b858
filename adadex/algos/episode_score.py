"""The score of one grasp episode that the edit search, reference refinement and the edit policy share: 1 for a
success, else partial credit for how far the object rose (so a near-lift beats a push), 0 below a floor."""

from __future__ import annotations


def lift_score(success: bool, max_lift: float, success_lift: float, lift_credit: float,
               lift_floor: float | None = None) -> float:
    """1.0 for a success; else lift_credit x min(max_lift / success_lift, 1), or 0.0 when the object rose less than
    `lift_floor` (m; None: no floor). A lift below the start (the object tipped or sank) counts as 0."""
    if success:
        return 1.0
    if lift_floor is not None and not max_lift >= lift_floor:
        return 0.0
    return lift_credit * min(max(max_lift, 0.0) / success_lift, 1.0)
