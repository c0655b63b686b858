"""The synthetic demonstrations' hand: a kinematic 21-keypoint right-hand skeleton (MANO joint order, adult-male bone
lengths, project choices: docs/demos.md) and the wrist frame read from keypoints (also DexYCB's, adadex.demos.dexycb).

Hand-local frame (same as `HumanDemo`'s wrist convention): x from the wrist toward the middle-finger
knuckle, y the palm normal (out of the palm), z = x cross y toward the thumb. Fingers flex toward +y.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from adadex.geometry import (
    matrix_to_quat_np,
    quat_continuous_np,
)

# --------------------------------------------------------------------------------------------------
# wrist frame (rotation helpers: adadex.geometry; quaternions are wxyz)


def wrist_rotation_from_keypoints(kp: np.ndarray) -> np.ndarray:
    """[..., 21, 3] keypoints -> [..., 3, 3] wrist frame (columns x, y, z), HumanDemo's convention.

    x: wrist (0) -> middle knuckle (9); z: the index-knuckle (5) minus little-knuckle (17) direction
    made orthogonal to x (toward the thumb on a right hand); y = z cross x (palm normal, out of the palm).
    """
    kp = np.asarray(kp, dtype=np.float64)
    x = kp[..., 9, :] - kp[..., 0, :]
    x = x / np.linalg.norm(x, axis=-1, keepdims=True)
    a = kp[..., 5, :] - kp[..., 17, :]
    z = a - np.sum(a * x, axis=-1, keepdims=True) * x
    z = z / np.linalg.norm(z, axis=-1, keepdims=True)
    y = np.cross(z, x)
    return np.stack([x, y, z], axis=-1)


def wrist_quat_from_keypoints(kp: np.ndarray) -> np.ndarray:
    """[T, 21, 3] -> [T, 4] wxyz, sign-continuous over time."""
    return quat_continuous_np(matrix_to_quat_np(wrist_rotation_from_keypoints(kp)))


# --------------------------------------------------------------------------------------------------
# hand skeleton


@dataclass(frozen=True)
class HandModel:
    """Right-hand skeleton in the hand-local frame. Lengths in metres (project choice: adult male,
    hand length wrist-to-middle-tip ~0.195 m; each finger a chain MCP -> PIP -> DIP -> tip)."""

    # knuckle (MCP) positions relative to the wrist keypoint, in the palm plane (y = 0)
    knuckles: dict[str, tuple[float, float, float]] = field(
        default_factory=lambda: {
            "index": (0.094, 0.0, 0.024),
            "middle": (0.097, 0.0, 0.0),
            "ring": (0.090, 0.0, -0.019),
            "little": (0.081, 0.0, -0.037),
        }
    )
    phalanges: dict[str, tuple[float, float, float]] = field(
        default_factory=lambda: {
            "index": (0.043, 0.026, 0.021),
            "middle": (0.047, 0.029, 0.022),
            "ring": (0.044, 0.028, 0.022),
            "little": (0.034, 0.020, 0.020),
        }
    )
    splay_deg: dict[str, float] = field(
        default_factory=lambda: {"index": 4.0, "middle": 0.0, "ring": -4.0, "little": -9.0}
    )
    thumb_base: tuple[float, float, float] = (0.024, 0.012, 0.022)  # CMC keypoint (1)
    thumb_bones: tuple[float, float, float] = (0.045, 0.033, 0.027)  # CMC->MCP, MCP->IP, IP->tip
    # thumb metacarpal direction, open (opposition 0) and fully opposed (1), hand-local
    thumb_open_dir: tuple[float, float, float] = (0.50, -0.12, 0.86)
    thumb_opposed_dir: tuple[float, float, float] = (0.60, 0.70, 0.38)
    # full-closure joint angles (deg): fingers MCP, PIP (DIP = 2/3 PIP); thumb CMC, MCP, IP
    finger_max_deg: tuple[float, float] = (85.0, 100.0)
    thumb_max_deg: tuple[float, float, float] = (15.0, 50.0, 70.0)

    FINGERS = ("index", "middle", "ring", "little")

    def bone_pairs(self) -> list[tuple[int, int]]:
        pairs = [(0, 1), (1, 2), (2, 3), (3, 4)]
        for f in range(4):
            b = 5 + 4 * f
            pairs += [(0, b), (b, b + 1), (b + 1, b + 2), (b + 2, b + 3)]
        return pairs

    def local_keypoints(self, finger_s: np.ndarray, thumb_phi: float, thumb_s: float,
                        profile: tuple[float, float] = (1.0, 1.0), only: int | None = None) -> np.ndarray:
        """[21, 3] keypoints in the hand frame. finger_s: 4 closures in [0, 1] (index..little);
        thumb_phi: opposition in [0, 1]; thumb_s: thumb closure in [0, 1]; profile scales the MCP and
        PIP ranges (a wrap flexes the MCP more, a pinch less). only: compute one chain (0-3 a finger,
        4 the thumb; the other rows stay 0): the same numbers for that chain at a fifth of the cost."""
        kp = np.zeros((21, 3))
        y = np.array([0.0, 1.0, 0.0])
        mcp_max = np.deg2rad(self.finger_max_deg[0]) * profile[0]
        pip_max = np.deg2rad(self.finger_max_deg[1]) * profile[1]
        for i, f in enumerate(self.FINGERS):
            if only is not None and only != i:
                continue
            s = float(finger_s[i])
            sp = np.deg2rad(self.splay_deg[f]) * (1.0 - 0.6 * s)  # fingers close together as they curl
            d0 = np.array([np.cos(sp), 0.0, np.sin(sp)])
            a_mcp, a_pip = s * mcp_max, s * pip_max
            angles = np.cumsum([a_mcp, a_pip, a_pip * 2.0 / 3.0])
            p = np.array(self.knuckles[f], dtype=np.float64)
            b = 5 + 4 * i
            kp[b] = p
            for k, (length, ang) in enumerate(zip(self.phalanges[f], angles)):
                p = p + length * (np.cos(ang) * d0 + np.sin(ang) * y)
                kp[b + 1 + k] = p
        if only is not None and only != 4:
            return kp
        # thumb: metacarpal direction blends from open to opposed; joints bend toward the palm/fingers
        d_open = np.asarray(self.thumb_open_dir) / np.linalg.norm(self.thumb_open_dir)
        d_opp = np.asarray(self.thumb_opposed_dir) / np.linalg.norm(self.thumb_opposed_dir)
        d0 = (1.0 - thumb_phi) * d_open + thumb_phi * d_opp
        d0 = d0 / np.linalg.norm(d0)
        target = np.array([0.35, 0.55, -0.75])  # toward the fingertips' side of the palm
        bdir = target - np.dot(target, d0) * d0
        bdir = bdir / np.linalg.norm(bdir)
        angles = np.cumsum(np.deg2rad(self.thumb_max_deg) * thumb_s)
        p = np.array(self.thumb_base, dtype=np.float64)
        kp[1] = p
        for k, (length, ang) in enumerate(zip(self.thumb_bones, angles)):
            p = p + length * (np.cos(ang) * d0 + np.sin(ang) * bdir)
            kp[2 + k] = p
        return kp


HAND = HandModel()


def hand_keypoints(rot: np.ndarray, wrist: np.ndarray, finger_s, thumb_phi, thumb_s, profile=(1.0, 1.0),
                   only: int | None = None):
    return HAND.local_keypoints(np.asarray(finger_s), thumb_phi, thumb_s, profile, only) @ rot.T + wrist
