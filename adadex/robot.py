"""Kinematic facts about the xArm7 + PSYONIC Ability Hand shared by retargeting and the envs.

Every joint sequence in the project is addressed by *name*, never by SAPIEN's internal order,
so retargeting (Pinocchio) and simulation (SAPIEN) cannot silently disagree.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

ARM_JOINTS: tuple[str, ...] = tuple(f"joint{i}" for i in range(1, 8))
FINGERS: tuple[str, ...] = ("thumb", "index", "middle", "ring", "pinky")
# The 6 actuated hand joints: thumb rotator (thumb_q1) and flexor (thumb_q2), one flexor per finger.
HAND_ACTUATED: tuple[str, ...] = ("thumb_q1", "thumb_q2", "index_q1", "middle_q1", "ring_q1", "pinky_q1")
# The 4 coupled joints follow their finger's q1 through the URDF's mimic rule.
MIMIC_JOINTS: dict[str, str] = {f"{f}_q2": f"{f}_q1" for f in FINGERS[1:]}
MIMIC_MULTIPLIER = 1.05851325
MIMIC_OFFSET = 0.72349796
# Full hand order used by RobotReference.qpos (10 joints), after the 7 arm joints.
HAND_JOINTS: tuple[str, ...] = (
    "thumb_q1", "thumb_q2",
    "index_q1", "index_q2",
    "middle_q1", "middle_q2",
    "ring_q1", "ring_q2",
    "pinky_q1", "pinky_q2",
)
REFERENCE_JOINTS: tuple[str, ...] = ARM_JOINTS + HAND_JOINTS  # 17, the RobotReference.qpos order
ACTUATED_JOINTS: tuple[str, ...] = ARM_JOINTS + HAND_ACTUATED  # 13, the action order

FINGERTIP_LINKS: tuple[str, ...] = tuple(f"{f}_tip" for f in FINGERS)
FINGER_CONTACT_LINKS: tuple[str, ...] = tuple(f"{f}_L2" for f in FINGERS)  # distal links (touch the object)
HAND_BASE_LINK = "base"  # the Ability hand's base link, end of the xArm7 chain

# Project choice (DESIGN.md section 3, measured): the tendon-coupled q2 = 1.0585 q1 + 0.7235 meets
# q2's upper limit 2.6586 at q1 = 1.83 and the state goes NaN past ~1.75. Cap the finger flexors here.
FINGER_Q1_CAP = 1.7

# Project choice: the arm base stands on the table top (world z = 0) at x = -0.55 m, facing +x.
# Objects are placed around the world origin, well inside the xArm7's 0.7 m reach.
ROBOT_BASE_POSITION = np.array([-0.55, 0.0, 0.0])


def urdf_path() -> Path:
    """The xArm7 + Ability URDF that mani-skill ships (meshes beside it)."""
    from mani_skill import PACKAGE_ASSET_DIR

    path = Path(PACKAGE_ASSET_DIR) / "robots" / "xarm7" / "xarm7_ability_right_hand.urdf"
    if not path.exists():
        raise FileNotFoundError(f"mani-skill's xArm7+Ability URDF is missing: {path}")
    return path


def mimic_q2(q1: np.ndarray | float) -> np.ndarray:
    """Second finger joint from the first, exactly as the URDF's mimic tag."""
    return MIMIC_MULTIPLIER * np.asarray(q1) + MIMIC_OFFSET


def expand_hand(actuated: np.ndarray) -> np.ndarray:
    """[..., 6] actuated hand values (HAND_ACTUATED order) -> [..., 10] in HAND_JOINTS order."""
    a = np.asarray(actuated, dtype=np.float64)
    if a.shape[-1] != 6:
        raise ValueError(f"expected 6 actuated hand values, got shape {a.shape}")
    out = np.empty(a.shape[:-1] + (10,), dtype=np.float64)
    out[..., 0] = a[..., 0]
    out[..., 1] = a[..., 1]
    for i in range(4):
        out[..., 2 + 2 * i] = a[..., 2 + i]
        out[..., 3 + 2 * i] = mimic_q2(a[..., 2 + i])
    return out


def actuated_from_reference(qpos17: np.ndarray) -> np.ndarray:
    """[..., 17] REFERENCE_JOINTS -> [..., 13] ACTUATED_JOINTS."""
    idx = [REFERENCE_JOINTS.index(n) for n in ACTUATED_JOINTS]
    return np.asarray(qpos17)[..., idx]
