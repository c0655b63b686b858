"""`RobotReference`: the robot trajectory built from one human demo, read by the envs and rewards.

Frames: positions in metres, quaternions wxyz. World = the table frame of the demo.
Fingertip poses are expressed in the *object's* frame, so rewards built on them are object-relative.
"""

from __future__ import annotations

import functools
import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from adadex.io import read_npz, save_npz_atomic
from adadex.robot import REFERENCE_JOINTS


class ReferenceError(ValueError):
    """A reference file that cannot be used; the message names the problem in one line."""


QUAT_NORM_TOL = 1e-3  # |norm - 1| allowed on every stored quaternion (they are written normalised)
JOINT_LIMIT_TOL = 1e-3  # rad beyond the URDF limits (retargeting clips to them; this absorbs rounding)


@functools.lru_cache(maxsize=1)
def joint_limits() -> tuple[np.ndarray, np.ndarray] | None:
    """(lower, upper) [17] in REFERENCE_JOINTS order from the xArm7 + Ability URDF (the file
    adadex.robot.urdf_path() names; the same limits adadex.retarget.kinematics reads through Pinocchio),
    parsed without importing mani_skill or Pinocchio. None when the URDF is not installed."""
    import importlib.util
    import xml.etree.ElementTree as ET

    try:
        spec = importlib.util.find_spec("mani_skill")
        roots = list(spec.submodule_search_locations or []) if spec else []
        path = next((Path(r) / "assets" / "robots" / "xarm7" / "xarm7_ability_right_hand.urdf" for r in roots), None)
        if path is None or not path.is_file():
            from adadex.robot import urdf_path

            path = urdf_path()
        limits = {}
        for j in ET.parse(path).getroot().iter("joint"):
            lim = j.find("limit")
            if lim is not None and j.get("name") in REFERENCE_JOINTS and j.get("type") in ("revolute", "prismatic"):
                limits[j.get("name")] = (float(lim.get("lower")), float(lim.get("upper")))
    except Exception:  # noqa: BLE001 - no URDF here: the limit check is skipped, the others still run
        return None
    if set(limits) != set(REFERENCE_JOINTS):
        return None
    return (np.array([limits[n][0] for n in REFERENCE_JOINTS]), np.array([limits[n][1] for n in REFERENCE_JOINTS]))


@dataclass
class RobotReference:
    name: str  # the demo's name, e.g. "sugar_pose2"
    object_id: str
    qpos: np.ndarray  # [T, 17] REFERENCE_JOINTS order (7 arm + 10 hand, mimic-consistent)
    fingertip_rel_obj: np.ndarray  # [T, 5, 7] fingertip poses in the object frame
    hand_base_pose: np.ndarray  # [T, 7] hand base ("base" link) pose in world
    object_pose: np.ndarray  # [T, 7] object pose in world (from the demo)
    pregrasp_index: int  # last frame before the hand closes on the object
    fingertip_err: np.ndarray  # [T] mean human-vs-robot fingertip distance after retargeting (m)
    ik_err_pos: np.ndarray  # [T] hand-base position residual of the arm IK (m)
    ik_err_rot: np.ndarray  # [T] hand-base rotation residual of the arm IK (rad)
    fps: float
    joint_names: tuple[str, ...] = REFERENCE_JOINTS
    provenance: dict[str, Any] = field(default_factory=dict)  # demo source, settings, settings hash

    def __post_init__(self) -> None:
        for key in ("qpos", "fingertip_rel_obj", "hand_base_pose", "object_pose", "fingertip_err", "ik_err_pos", "ik_err_rot"):
            setattr(self, key, np.asarray(getattr(self, key), dtype=np.float64))
        self.joint_names = tuple(self.joint_names)
        self.validate()

    @property
    def num_frames(self) -> int:
        return int(self.qpos.shape[0])

    def lift_onset_frame(self, rise: float = 0.01) -> int | None:
        """The first frame whose object is `rise` m (default 1 cm) above its first frame's: where the demonstration
        starts to lift it; None when it never rises that far."""
        z = self.object_pose[:, 2]
        up = np.nonzero(z > z[0] + rise)[0]
        return int(up[0]) if len(up) else None

    def content_hash(self) -> str:
        """sha256 (first 16 hex digits) of what an env and a reward read: joints, fingertips, object and
        hand-base poses, frame rate, pre-grasp index and the playback schedule. Results record it as
        `reference_hash`, so a table can tell reference versions apart."""
        import hashlib

        h = hashlib.sha256()
        for arr in (self.qpos, self.fingertip_rel_obj, self.object_pose, self.hand_base_pose):
            h.update(np.ascontiguousarray(np.round(arr, 9), dtype=np.float64).tobytes())
        h.update(json.dumps([self.fps, self.pregrasp_index, self.provenance.get("schedule", "spread")]).encode())
        return h.hexdigest()[:16]

    def validate(self) -> None:
        where = f"reference {self.name!r}"
        t = self.qpos.shape[0]
        if t < 2:  # the following reward measures progress from the first frame to the last
            raise ReferenceError(f"{where}: a trajectory needs at least 2 frames, got {t}")
        shapes = {
            "qpos": (t, 17),
            "fingertip_rel_obj": (t, 5, 7),
            "hand_base_pose": (t, 7),
            "object_pose": (t, 7),
            "fingertip_err": (t,),
            "ik_err_pos": (t,),
            "ik_err_rot": (t,),
        }
        for key, shape in shapes.items():
            arr = getattr(self, key)
            if arr.shape != shape:
                raise ReferenceError(f"{where}: {key} must have shape {list(shape)}, got {list(arr.shape)}")
            if not np.all(np.isfinite(arr)):
                raise ReferenceError(f"{where}: {key} contains NaN or inf")
        if self.joint_names != REFERENCE_JOINTS:
            raise ReferenceError(f"{where}: joint_names differ from adadex.robot.REFERENCE_JOINTS")
        if not 0 <= self.pregrasp_index < t:
            raise ReferenceError(f"{where}: pregrasp_index {self.pregrasp_index} outside [0, {t})")
        if not (np.isfinite(self.fps) and self.fps > 0):
            raise ReferenceError(f"{where}: fps must be positive, got {self.fps}")
        for key, q in (("hand_base_pose quaternion", self.hand_base_pose[:, 3:]),
                       ("fingertip_rel_obj quaternion", self.fingertip_rel_obj[..., 3:]),
                       ("object_pose quaternion", self.object_pose[:, 3:])):
            err = np.abs(np.linalg.norm(q, axis=-1) - 1.0)
            if err.size and float(err.max()) > QUAT_NORM_TOL:
                frame = int(np.unravel_index(int(np.argmax(err)), err.shape)[0])
                raise ReferenceError(f"{where}: {key} is not unit length (max |norm-1| = {float(err.max()):.3g} "
                                     f"at frame {frame})")
        limits = joint_limits()
        if limits is not None:
            lo, hi = limits
            over = np.maximum(lo - self.qpos, self.qpos - hi)  # > 0 outside [lo, hi]
            if float(over.max()) > JOINT_LIMIT_TOL:
                f, j = np.unravel_index(int(np.argmax(over)), over.shape)
                raise ReferenceError(f"{where}: qpos of {REFERENCE_JOINTS[j]} = {self.qpos[f, j]:.4g} rad at frame {f} "
                                     f"is outside its limits [{lo[j]:.4g}, {hi[j]:.4g}]")

    def save(self, path: str | Path) -> None:
        save_npz_atomic(
            path,
            dict(
                name=np.array(self.name),
                object_id=np.array(self.object_id),
                qpos=self.qpos,
                fingertip_rel_obj=self.fingertip_rel_obj,
                hand_base_pose=self.hand_base_pose,
                object_pose=self.object_pose,
                pregrasp_index=np.array(self.pregrasp_index),
                fingertip_err=self.fingertip_err,
                ik_err_pos=self.ik_err_pos,
                ik_err_rot=self.ik_err_rot,
                fps=np.array(self.fps),
                joint_names=np.array(self.joint_names),
                provenance=np.array(json.dumps(self.provenance, sort_keys=True)),
            ),
        )

    @classmethod
    def load(cls, path: str | Path) -> RobotReference:
        z = read_npz(path, ReferenceError, "reference")
        try:
            fields = dict(
                name=str(z["name"]),
                object_id=str(z["object_id"]),
                qpos=z["qpos"],
                fingertip_rel_obj=z["fingertip_rel_obj"],
                hand_base_pose=z["hand_base_pose"],
                object_pose=z["object_pose"],
                pregrasp_index=int(z["pregrasp_index"]),
                fingertip_err=z["fingertip_err"],
                ik_err_pos=z["ik_err_pos"],
                ik_err_rot=z["ik_err_rot"],
                fps=float(z["fps"]),
                joint_names=tuple(str(s) for s in z["joint_names"]),
                provenance=json.loads(str(z["provenance"])),
            )
        except KeyError as e:
            raise ReferenceError(f"reference file {path} lacks the array {e}") from None
        return cls(**fields)
