"""Read one DexYCB sequence into a `HumanDemo` in the table frame.

Expected layout (DexYCB's own; see docs/demos.md):

    <seq_dir>/meta.yml          ycb_ids, ycb_grasp_ind, mano_sides, serials, extrinsics, num_frames, mano_calib
    <seq_dir>/pose.npz          pose_y [T, n_obj, 7] rows (qx, qy, qz, qw, tx, ty, tz) in the master camera frame
                                (invalid rows are (0, 0, 0, 1, 0, 0, 0)); pose_m [T, 1, 51]
    <seq_dir>/<serial>/labels_%06d.npz   joint_3d [1, 21, 3] in that camera's frame, -1 where invalid
    <calib_dir>/extrinsics_<id>/extrinsics.yml
                                extrinsics: {<serial>: 12 floats (3x4 camera -> master, row-major),
                                             apriltag: 12 floats (tag/table frame -> master)}, master: <serial>

The table frame is DexYCB's AprilTag frame (z up, origin on the table): p_table = R_tag^T (p_master - t_tag).
"""

from __future__ import annotations

import zipfile
from pathlib import Path
from typing import Any

import numpy as np

from adadex.demos.hand_skeleton import wrist_quat_from_keypoints
from adadex.demos.human_demo import DemoError, HumanDemo
from adadex.geometry import matrix_to_quat_np, quat_continuous_np, quat_to_matrix_np
from adadex.io import read_yaml
from adadex.objects import DEXYCB_ID_TO_NAME

DEXYCB_FPS = 30.0
MIN_FRAMES = 10  # project choice: fewer valid hand frames than this is not a usable demonstration
_INVALID_POSE_Y = np.array([0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0])


def _load_yaml(path: Path) -> dict:
    data = read_yaml(path, DemoError, "DexYCB file")
    if not isinstance(data, dict):
        raise DemoError(f"cannot parse {path}: expected a mapping")
    return data


def _load_npz(path: Path, keys: tuple[str, ...]) -> dict[str, np.ndarray]:
    if not path.exists():
        raise DemoError(f"DexYCB file not found: {path}")
    try:
        with np.load(path, allow_pickle=False) as z:
            missing = [k for k in keys if k not in z.files]
            if missing:
                raise DemoError(f"{path}: missing key(s) {missing}")
            return {k: np.asarray(z[k], dtype=np.float64) for k in keys}
    except DemoError:
        raise
    except (OSError, ValueError, EOFError, zipfile.BadZipFile, KeyError) as e:
        msg = " ".join(str(e).split()) or type(e).__name__
        raise DemoError(f"cannot read {path}: {type(e).__name__}: {msg}") from None


def _key(meta: dict, key: str, path: Path) -> Any:
    if key not in meta:
        raise DemoError(f"{path}: missing key {key!r}")
    return meta[key]


def _mat34(values, what: str, path: Path) -> tuple[np.ndarray, np.ndarray]:
    a = np.asarray(values, dtype=np.float64)
    if a.size != 12:
        raise DemoError(f"{path}: {what} must have 12 numbers, got {a.size}")
    a = a.reshape(3, 4)
    return a[:, :3], a[:, 3]


def _interpolate_gaps(values: np.ndarray, valid: np.ndarray) -> np.ndarray:
    """Linear interpolation over time of [T, ...] where valid is False (valid at both ends)."""
    out = values.copy()
    t = np.arange(len(values))
    flat = out.reshape(len(values), -1)
    for j in range(flat.shape[1]):
        flat[~valid, j] = np.interp(t[~valid], t[valid], flat[valid, j])
    return flat.reshape(values.shape)


def read_dexycb_sequence(seq_dir: str | Path, calib_dir: str | Path, name: str | None = None,
                         camera: str | None = None) -> HumanDemo:
    """One DexYCB sequence -> `HumanDemo` (table frame, quaternions wxyz).

    camera: serial whose `joint_3d` labels are used (default: the calibration's master camera, else
    the first serial). Leading and trailing frames without a valid hand are dropped; interior gaps
    are interpolated linearly (keypoints, object position) and by re-normalised linear blend (quaternion).
    """
    seq_dir, calib_dir = Path(seq_dir), Path(calib_dir)
    meta_path = seq_dir / "meta.yml"
    meta = _load_yaml(meta_path)
    sides = list(_key(meta, "mano_sides", meta_path))
    if sides != ["right"]:
        if "left" in sides:
            raise DemoError(f"{seq_dir}: left-hand sequences are not supported: the robot is a right Ability hand")
        raise DemoError(f"{seq_dir}: expected one right hand in mano_sides, got {sides}")
    ycb_ids = list(_key(meta, "ycb_ids", meta_path))
    grasp_ind = int(_key(meta, "ycb_grasp_ind", meta_path))
    if not 0 <= grasp_ind < len(ycb_ids):
        raise DemoError(f"{meta_path}: ycb_grasp_ind {grasp_ind} out of range for {len(ycb_ids)} objects")
    ycb_id = int(ycb_ids[grasp_ind])
    if ycb_id not in DEXYCB_ID_TO_NAME:
        known = ", ".join(f"{k} {v}" for k, v in sorted(DEXYCB_ID_TO_NAME.items()))
        raise DemoError(f"{seq_dir}: grasped DexYCB object id {ycb_id} is not one of the project's objects ({known})")
    object_id = DEXYCB_ID_TO_NAME[ycb_id]
    serials = [str(s) for s in _key(meta, "serials", meta_path)]
    num_frames = int(_key(meta, "num_frames", meta_path))
    extr_id = str(_key(meta, "extrinsics", meta_path))

    extr_path = calib_dir / f"extrinsics_{extr_id}" / "extrinsics.yml"
    extr_all = _load_yaml(extr_path)
    extr = _key(extr_all, "extrinsics", extr_path)
    if not isinstance(extr, dict) or "apriltag" not in extr:
        raise DemoError(f"{extr_path}: missing 'extrinsics: apriltag'")
    extr = {str(k): v for k, v in extr.items()}
    if camera is None:
        master = str(extr_all.get("master", ""))
        camera = master if master in serials else serials[0]
    camera = str(camera)
    if camera not in serials:
        raise DemoError(f"{seq_dir}: camera {camera} not in serials {serials}")
    if camera not in extr:
        raise DemoError(f"{extr_path}: no extrinsics for camera {camera}")
    r_cam, t_cam = _mat34(extr[camera], f"extrinsics[{camera}]", extr_path)
    r_tag, t_tag = _mat34(extr["apriltag"], "extrinsics[apriltag]", extr_path)

    # master -> table: inverse of the tag-to-master transform
    def master_to_table(p: np.ndarray) -> np.ndarray:
        return (p - t_tag) @ r_tag

    pose_path = seq_dir / "pose.npz"
    pose = _load_npz(pose_path, ("pose_y", "pose_m"))
    pose_y = pose["pose_y"]
    if pose_y.ndim != 3 or pose_y.shape[1:] != (len(ycb_ids), 7) or pose_y.shape[0] < num_frames:
        raise DemoError(f"{pose_path}: pose_y must be [{num_frames}, {len(ycb_ids)}, 7], got {list(pose_y.shape)}")

    joints = np.empty((num_frames, 21, 3))
    for t in range(num_frames):
        lab_path = seq_dir / camera / f"labels_{t:06d}.npz"
        j = _load_npz(lab_path, ("joint_3d",))["joint_3d"]
        if j.shape != (1, 21, 3):
            raise DemoError(f"{lab_path}: joint_3d must be [1, 21, 3], got {list(j.shape)}")
        joints[t] = j[0]
    hand_valid = ~np.all(joints == -1.0, axis=(1, 2)) & np.all(np.isfinite(joints), axis=(1, 2))
    joints = joints @ r_cam.T + t_cam  # camera -> master
    joints = master_to_table(joints)

    py = pose_y[:num_frames, grasp_ind]
    obj_valid = ~np.all(np.isclose(py, _INVALID_POSE_Y), axis=1)
    q_master = py[:, [3, 0, 1, 2]]  # xyzw -> wxyz
    q_norm = np.linalg.norm(q_master, axis=1)
    obj_valid &= q_norm > 1e-6
    if not np.any(obj_valid):
        raise DemoError(f"{pose_path}: the grasped object has no valid pose")
    r_obj = np.zeros((num_frames, 3, 3))
    r_obj[obj_valid] = r_tag.T @ quat_to_matrix_np(q_master[obj_valid])
    p_obj = master_to_table(py[:, 4:])

    idx = np.flatnonzero(hand_valid)
    if len(idx) < MIN_FRAMES:
        raise DemoError(f"{seq_dir}: only {len(idx)} frames with a valid hand (need {MIN_FRAMES})")
    keep = slice(idx[0], idx[-1] + 1)
    joints, hand_valid = joints[keep], hand_valid[keep]
    r_obj, p_obj, obj_valid = r_obj[keep], p_obj[keep], obj_valid[keep]
    joints = _interpolate_gaps(joints, hand_valid)
    if not np.all(obj_valid):
        if not np.any(obj_valid):
            raise DemoError(f"{pose_path}: the grasped object has no valid pose while the hand is visible")
        # hold the nearest valid pose at the ends, interpolate inside
        t_all = np.arange(len(obj_valid))
        p_obj = np.stack([np.interp(t_all, t_all[obj_valid], p_obj[obj_valid, k]) for k in range(3)], axis=1)
        q = quat_continuous_np(matrix_to_quat_np(r_obj[obj_valid]))
        qi = np.stack([np.interp(t_all, t_all[obj_valid], q[:, k]) for k in range(4)], axis=1)
        r_obj = quat_to_matrix_np(qi / np.linalg.norm(qi, axis=1, keepdims=True))
    obj_quat = quat_continuous_np(matrix_to_quat_np(r_obj))

    provenance: dict[str, Any] = {
        "source": "dexycb",
        "sequence": str(seq_dir),
        "camera": camera,
        "extrinsics": extr_id,
        "ycb_id": ycb_id,
        "frames_kept": [int(idx[0]), int(idx[-1])],
        "frames_interpolated": int(np.sum(~hand_valid)),
        "mano_calib": list(meta.get("mano_calib", []) or []),
    }
    provenance.update(_estimate_phases(joints, p_obj))
    return HumanDemo(
        name=name or f"dexycb_{seq_dir.parent.name}_{seq_dir.name}",
        object_id=object_id,
        keypoints=joints,
        wrist_quat=wrist_quat_from_keypoints(joints),
        object_pose=np.concatenate([p_obj, obj_quat], axis=1),
        fps=DEXYCB_FPS,
        provenance=provenance,
    )


def _estimate_phases(joints: np.ndarray, p_obj: np.ndarray) -> dict[str, int]:
    """Heuristic phase marks (project choice): lift starts when the object has moved 1 cm; the
    pre-grasp frame is the last frame before it at which the mean fingertip-to-object distance is
    still more than 2 cm above its minimum over the approach."""
    moved = np.linalg.norm(p_obj - p_obj[0], axis=1) > 0.01
    lift = int(np.argmax(moved)) if np.any(moved) else len(p_obj) - 1
    tips = joints[:, [4, 8, 12, 16, 20]]
    dist = np.linalg.norm(tips - p_obj[:, None], axis=-1).mean(axis=1)
    dmin = float(dist[: lift + 1].min())
    far = np.flatnonzero(dist[: lift + 1] > dmin + 0.02)
    pre = int(far[-1]) if len(far) else 0
    return {"pregrasp_frame": pre, "lift_start_frame": lift, "pregrasp_frame_estimated": True}
