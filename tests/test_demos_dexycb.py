"""DexYCB reader on fixture folders written in DexYCB's own layout (tmp_path)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml

from adadex.demos import DemoError, load_demo
from adadex.demos.dexycb import read_dexycb_sequence
from adadex.geometry import axis_angle_to_matrix_np, matrix_to_quat_np, quat_to_matrix_np

SERIALS = ["836212060125", "840412060917"]
MASTER = "840412060917"
GAP = 40  # an interior frame without hand labels


def _rt(axis, angle, t):
    return axis_angle_to_matrix_np(axis, angle), np.asarray(t, dtype=np.float64)


# tag (table) -> master and camera -> master, arbitrary but fixed
R_TAG, T_TAG = _rt((0.3, -1.0, 0.2), 2.1, (0.12, -0.35, 0.9))
CAMS = {SERIALS[0]: _rt((1.0, 0.4, -0.3), 0.7, (0.5, 0.1, -0.2)), SERIALS[1]: (np.eye(3), np.zeros(3))}


def _flat(r, t):
    return np.concatenate([r, t[:, None]], axis=1).reshape(-1).tolist()


def write_fixture(root: Path, demo, sides=("right",), ycb_ids=(1, 5, 12), grasp_ind=1, n_lead=3) -> tuple[Path, Path]:
    """Write `demo` (table frame) as a DexYCB sequence + calibration; the first n_lead frames and frame GAP
    have no hand."""
    seq = root / "20200709-subject-01" / "20200709_141754"
    calib = root / "calibration"
    seq.mkdir(parents=True)
    (calib / "extrinsics_20200702-151821").mkdir(parents=True)
    extr = {"extrinsics": {s: _flat(*CAMS[s]) for s in SERIALS}, "master": MASTER}
    extr["extrinsics"]["apriltag"] = _flat(R_TAG, T_TAG)
    (calib / "extrinsics_20200702-151821" / "extrinsics.yml").write_text(yaml.safe_dump(extr))
    t_total = demo.num_frames
    meta = {"extrinsics": "20200702-151821", "mano_calib": ["20200709-subject-01"], "mano_sides": list(sides),
            "num_frames": t_total, "serials": SERIALS, "ycb_grasp_ind": grasp_ind, "ycb_ids": list(ycb_ids)}
    (seq / "meta.yml").write_text(yaml.safe_dump(meta))
    pose_y = np.tile(np.array([0, 0, 0, 1, 0, 0, 0], np.float64), (t_total, len(ycb_ids), 1))
    r_m = R_TAG @ quat_to_matrix_np(demo.object_pose[:, 3:])

    q = matrix_to_quat_np(r_m)  # wxyz
    pose_y[:, grasp_ind, :4] = q[:, [1, 2, 3, 0]]
    pose_y[:, grasp_ind, 4:] = demo.object_pose[:, :3] @ R_TAG.T + T_TAG
    np.savez(seq / "pose.npz", pose_y=pose_y.astype(np.float32), pose_m=np.zeros((t_total, 1, 51), np.float32))
    kp_master = demo.keypoints @ R_TAG.T + T_TAG
    for s in SERIALS:
        (seq / s).mkdir()
        r_c, t_c = CAMS[s]
        kp_cam = (kp_master - t_c) @ r_c
        for t in range(t_total):
            j = kp_cam[t][None].astype(np.float32)
            if t < n_lead or t == GAP:
                j = -np.ones((1, 21, 3), np.float32)
            np.savez(seq / s / f"labels_{t:06d}.npz", joint_3d=j, pose_m=np.zeros((1, 51), np.float32))
    return seq, calib


@pytest.fixture(scope="module")
def truth():
    return load_demo("mustard_pose1")


def test_round_trip_to_table_frame(tmp_path, truth):
    seq, calib = write_fixture(tmp_path, truth)
    for camera in (None, SERIALS[0]):
        d = read_dexycb_sequence(seq, calib, name="fx", camera=camera)
        assert d.provenance["source"] == "dexycb" and d.object_id == "mustard" and d.fps == 30.0
        ref_kp, ref_q, ref_obj = truth.keypoints[3:], truth.wrist_quat[3:], truth.object_pose[3:]
        assert d.num_frames == truth.num_frames - 3
        ok = np.arange(d.num_frames) != GAP - 3
        assert np.max(np.abs(d.keypoints[ok] - ref_kp[ok])) < 1e-6
        assert np.max(np.abs(d.object_pose[:, :3] - ref_obj[:, :3])) < 1e-6
        dots = np.abs(np.sum(d.object_pose[:, 3:] * ref_obj[:, 3:], axis=1))
        assert np.min(dots) > 1 - 1e-9
        wdots = np.abs(np.sum(d.wrist_quat[ok] * ref_q[ok], axis=1))
        assert np.min(wdots) > 1 - 1e-9
        # the interior gap is interpolated, close to the truth
        assert np.max(np.linalg.norm(d.keypoints[GAP - 3] - ref_kp[GAP - 3], axis=-1)) < 0.01
        assert d.provenance["frames_interpolated"] == 1


def test_left_hand_rejected(tmp_path, truth):
    seq, calib = write_fixture(tmp_path, truth, sides=("left",))
    with pytest.raises(DemoError, match="left-hand sequences are not supported") as e:
        read_dexycb_sequence(seq, calib)
    assert "\n" not in str(e.value)


def test_unknown_object_rejected(tmp_path, truth):
    seq, calib = write_fixture(tmp_path, truth, ycb_ids=(1, 7, 12))
    with pytest.raises(DemoError, match="object id 7") as e:
        read_dexycb_sequence(seq, calib)
    assert "\n" not in str(e.value)


def test_missing_file(tmp_path, truth):
    seq, calib = write_fixture(tmp_path, truth)
    (seq / MASTER / "labels_000010.npz").unlink()
    with pytest.raises(DemoError, match="labels_000010.npz") as e:
        read_dexycb_sequence(seq, calib)
    assert "\n" not in str(e.value)
    (calib / "extrinsics_20200702-151821" / "extrinsics.yml").unlink()
    with pytest.raises(DemoError, match="extrinsics.yml"):
        read_dexycb_sequence(seq, calib)


def test_truncated_npz_and_missing_key(tmp_path, truth):
    seq, calib = write_fixture(tmp_path, truth)
    data = (seq / "pose.npz").read_bytes()
    (seq / "pose.npz").write_bytes(data[: len(data) // 2])
    with pytest.raises(DemoError, match="pose.npz") as e:
        read_dexycb_sequence(seq, calib)
    assert "\n" not in str(e.value)
    np.savez(seq / "pose.npz", pose_m=np.zeros((truth.num_frames, 1, 51)))
    with pytest.raises(DemoError, match="pose_y") as e:
        read_dexycb_sequence(seq, calib)
    assert "\n" not in str(e.value)


def test_too_few_valid_frames(tmp_path, truth):
    seq, calib = write_fixture(tmp_path, truth, n_lead=truth.num_frames - 5)
    with pytest.raises(DemoError, match="valid hand"):
        read_dexycb_sequence(seq, calib)
