"""Curriculum over the initial-pose noise factor sigma (DESIGN.md section 5)."""

from __future__ import annotations

from dataclasses import dataclass

MODES = ("fixed", "curriculum", "direct")

# [ours] The paper sweeps the success threshold zeta but reports no values; this grid spans
# "advance early" (0.5) to "advance only when nearly solved" (0.9).
ZETA_GRID: tuple[float, ...] = (0.5, 0.6, 0.7, 0.8, 0.9)


@dataclass
class CurriculumConfig:
    mode: str = "curriculum"  # "fixed": sigma = 0 always; "direct": sigma = 1 always; "curriculum"
    zeta: float = 0.8  # [ours, from ZETA_GRID] success-rate threshold that advances sigma
    increment: float = 0.01  # [paper] sigma step
    window: int = 100  # [ours] finished episodes in the recent success rate
    fixed_fraction: float = 0.4  # [paper] 80M of 200M steps at the fixed pose before the curriculum
    min_episodes_between_updates: int = 100  # [ours] fresh episodes needed between two increments
    clear_window_on_update: bool = True  # [ours] judge each new sigma only on episodes played at it
    p_max: float = 0.05  # [paper-level, DESIGN] max xy offset (m) at sigma = 1
    theta_max_deg: float = 30.0  # [paper-level, DESIGN] max yaw offset (deg) at sigma = 1
