"""`HumanDemo`: one human grasp demonstration in the table frame (z up, origin on the table top).

Keypoints follow MANO's joint order: 0 wrist, then 4 per finger from thumb to little;
fingertips are 4, 8, 12, 16, 20. Quaternions are wxyz inside the project.

Wrist frame convention (used to warm-start the robot hand base): x points from the wrist toward the
middle-finger knuckle, y is the palm normal pointing out of the palm (toward a grasped object),
z = x cross y (toward the thumb side of a right hand).
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from adadex.io import read_npz, save_npz_atomic
from adadex.objects import OBJECTS

FINGERTIP_KEYPOINTS = (4, 8, 12, 16, 20)
# Handedness (project choice): in the wrist frame built from the keypoints alone (x: wrist -> middle
# knuckle; z: little -> index knuckle, made orthogonal to x; y = z cross x), a right hand's fingertips lie
# on the palm side (+y: fingers flex toward the palm, the thumb sits in front of it); a mirrored (left)
# hand puts them on the back (-y). Measured: the shipped right-hand demos give about +45..+60 mm (mean over
# frames and the 5 tips), their mirror images the negatives, a straight-finger FK hand about +7 mm.
# A demo is refused below this margin.
PALM_SIDE_MIN_M = -0.005


def palm_side_offset(keypoints: np.ndarray) -> float:
    """Mean signed distance (m) of the 5 fingertips from the wrist along the keypoint palm normal (+y
    above): > 0 for a right hand, < 0 for a mirrored (left) one. NaN if the frame is degenerate."""
    kp = np.asarray(keypoints, dtype=np.float64)
    x = kp[:, 9] - kp[:, 0]
    a = kp[:, 5] - kp[:, 17]
    with np.errstate(invalid="ignore", divide="ignore"):
        x = x / np.linalg.norm(x, axis=-1, keepdims=True)
        z = a - np.sum(a * x, axis=-1, keepdims=True) * x
        z = z / np.linalg.norm(z, axis=-1, keepdims=True)
        y = np.cross(z, x)
        d = np.sum((kp[:, list(FINGERTIP_KEYPOINTS)] - kp[:, :1]) * y[:, None, :], axis=-1)
    d = d[np.all(np.isfinite(d), axis=-1)]
    return float(d.mean()) if d.size else float("nan")


class DemoError(ValueError):
    """A demonstration that cannot be used; the message names the problem in one line."""


@dataclass
class HumanDemo:
    name: str
    object_id: str  # project object name (adadex.objects.OBJECTS)
    keypoints: np.ndarray  # [T, 21, 3] metres, table frame
    wrist_quat: np.ndarray  # [T, 4] wxyz, wrist frame in the table frame (convention above)
    object_pose: np.ndarray  # [T, 7] position xyz + quaternion wxyz, table frame
    fps: float
    provenance: dict[str, Any] = field(default_factory=dict)  # must say source: synthetic | dexycb

    def __post_init__(self) -> None:
        self.keypoints = np.asarray(self.keypoints, dtype=np.float64)
        self.wrist_quat = np.asarray(self.wrist_quat, dtype=np.float64)
        self.object_pose = np.asarray(self.object_pose, dtype=np.float64)
        self.validate()

    @property
    def num_frames(self) -> int:
        return int(self.keypoints.shape[0])

    @property
    def fingertips(self) -> np.ndarray:
        """[T, 5, 3] thumb, index, middle, ring, little fingertip positions."""
        return self.keypoints[:, FINGERTIP_KEYPOINTS]

    @property
    def wrist(self) -> np.ndarray:
        return self.keypoints[:, 0]

    def validate(self) -> None:
        where = f"demo {self.name!r}"
        if self.object_id not in OBJECTS:
            raise DemoError(f"{where}: unknown object {self.object_id!r} (known: {sorted(OBJECTS)})")
        if self.keypoints.ndim != 3 or self.keypoints.shape[1:] != (21, 3):
            raise DemoError(f"{where}: keypoints must be [T, 21, 3], got {list(self.keypoints.shape)}")
        t = self.keypoints.shape[0]
        if t < 2:
            raise DemoError(f"{where}: needs at least 2 frames, got {t}")
        if self.wrist_quat.shape != (t, 4):
            raise DemoError(f"{where}: wrist_quat must be [{t}, 4], got {list(self.wrist_quat.shape)}")
        if self.object_pose.shape != (t, 7):
            raise DemoError(f"{where}: object_pose must be [{t}, 7], got {list(self.object_pose.shape)}")
        for key in ("keypoints", "wrist_quat", "object_pose"):
            if not np.all(np.isfinite(getattr(self, key))):
                raise DemoError(f"{where}: {key} contains NaN or inf")
        for key, q in (("wrist_quat", self.wrist_quat), ("object_pose quaternion", self.object_pose[:, 3:])):
            norms = np.linalg.norm(q, axis=-1)
            if np.max(np.abs(norms - 1.0)) > 1e-3:
                raise DemoError(f"{where}: {key} is not unit length (max |norm-1| = {np.max(np.abs(norms-1)):.3g})")
        if not (np.isfinite(self.fps) and self.fps > 0):
            raise DemoError(f"{where}: fps must be positive, got {self.fps}")
        if not isinstance(self.provenance, dict):
            raise DemoError(f"{where}: provenance must be a JSON object, got {type(self.provenance).__name__}")
        if self.provenance.get("source") not in ("synthetic", "dexycb"):
            raise DemoError(f"{where}: provenance['source'] must be 'synthetic' or 'dexycb'")
        side = palm_side_offset(self.keypoints)
        if not np.isfinite(side):
            raise DemoError(f"{where}: keypoints give no hand frame (wrist, knuckles 5 / 9 / 17 coincide)")
        if side < PALM_SIDE_MIN_M:
            raise DemoError(f"{where}: the keypoints are a left (mirrored) hand: the fingertips lie {-side * 1000:.0f} mm "
                            "behind the back of the hand in the keypoint wrist frame; the robot is a right Ability hand")

    def save(self, path: str | Path) -> None:
        """Write as npz atomically; byte-identical for identical content."""
        save_npz_atomic(
            path,
            dict(
                name=np.array(self.name),
                object_id=np.array(self.object_id),
                keypoints=self.keypoints,
                wrist_quat=self.wrist_quat,
                object_pose=self.object_pose,
                fps=np.array(self.fps),
                provenance=np.array(json.dumps(self.provenance, sort_keys=True)),
            ),
        )

    @classmethod
    def load(cls, path: str | Path) -> HumanDemo:
        z = read_npz(path, DemoError, "demo")
        try:
            fields = dict(
                name=str(z["name"]),
                object_id=str(z["object_id"]),
                keypoints=z["keypoints"],
                wrist_quat=z["wrist_quat"],
                object_pose=z["object_pose"],
                fps=float(z["fps"]),
                provenance=json.loads(str(z["provenance"])),
            )
        except KeyError as e:
            raise DemoError(f"demo file {path} lacks the array {e}") from None
        return cls(**fields)
