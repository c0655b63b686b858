"""Synthetic demos: shapes, determinism, contact, lift, bone lengths, reachability, CLI, load_demo."""

from __future__ import annotations

import numpy as np
import pytest

from adadex.demos import DATA_DIR, DEMO_NAMES, DemoError, HumanDemo, hand_skeleton, load_demo
from adadex.demos import synthetic as syn
from adadex.demos.__main__ import main as cli
from adadex.geometry import quat_to_matrix_np
from adadex.objects import OBJECTS
from adadex.robot import ROBOT_BASE_POSITION


@pytest.fixture(scope="module")
def demos():
    return {n: load_demo(n) for n in DEMO_NAMES}


def test_names_and_shapes(demos):
    assert set(DEMO_NAMES) == set(syn.DEMO_NAMES) and len(DEMO_NAMES) == 11
    for name, d in demos.items():
        assert d.name == name and d.provenance["source"] == "synthetic"
        assert 100 <= d.num_frames <= 140 and d.fps == 30.0
        assert d.keypoints.shape == (d.num_frames, 21, 3)
        p = d.provenance
        assert isinstance(p["pregrasp_frame"], int) and 0 < p["pregrasp_frame"] < p["grasp_frame"] < d.num_frames
        assert p["seed"] == syn.DEMO_SPECS[name].seed and p["grasp_type"] == syn.DEMO_SPECS[name].grasp_type


@pytest.mark.slow
def test_shipped_files_are_byte_identical_to_regeneration(tmp_path):
    assert cli(["generate", "--out", str(tmp_path)]) == 0
    for name in DEMO_NAMES:
        assert (tmp_path / f"{name}.npz").read_bytes() == (DATA_DIR / f"{name}.npz").read_bytes(), name


def test_fingertips_on_surface_at_grasp(demos):
    for name, d in demos.items():
        obj = OBJECTS[d.object_id]
        g = d.provenance["grasp_frame"]
        r = quat_to_matrix_np(d.object_pose[g, 3:])
        sd = syn.world_sdf(obj, r, d.object_pose[g, :3], d.fingertips[g])
        fingers = ("thumb", "index", "middle", "ring", "little")
        for i, f in enumerate(fingers):
            if f in d.provenance["contact_fingers"]:
                assert abs(sd[i]) < 0.01, (name, f, sd[i])
        # at the pre-grasp the open hand is near but not touching
        pre = d.provenance["pregrasp_frame"]
        r = quat_to_matrix_np(d.object_pose[pre, 3:])
        sd_pre = syn.world_sdf(obj, r, d.object_pose[pre, :3], d.keypoints[pre])
        assert np.min(sd_pre) > -0.002 and np.min(sd_pre) < 0.05, name


def test_lift_and_rigid_object_motion(demos):
    for name, d in demos.items():
        assert d.object_pose[-1, 2] - d.object_pose[0, 2] >= 0.2, name
        lift0 = d.provenance["lift_start_frame"]
        assert np.max(np.abs(d.object_pose[:lift0, :3] - d.object_pose[0, :3])) < 0.003, name
        # object stays fixed relative to the wrist during the lift (up to jitter)
        rel = [quat_to_matrix_np(d.wrist_quat[t]).T @ (d.object_pose[t, :3] - d.wrist[t]) for t in range(lift0, d.num_frames)]
        assert np.max(np.ptp(np.array(rel), axis=0)) < 0.01, name
    lying = demos["bleach_lying"]
    z_axis_end = quat_to_matrix_np(lying.object_pose[-1, 3:])[:, 2]
    z_axis_start = quat_to_matrix_np(lying.object_pose[0, 3:])[:, 2]
    assert abs(z_axis_start[2]) < 0.05 and z_axis_end[2] > 0.99  # rotated upright


def test_bone_lengths_constant_and_human_sized(demos):
    for name, d in demos.items():
        lengths = np.stack([np.linalg.norm(d.keypoints[:, a] - d.keypoints[:, b], axis=-1)
                            for a, b in hand_skeleton.HAND.bone_pairs()], axis=1)
        assert np.max(np.std(lengths, axis=0)) < 0.0015, name
        assert np.max(np.ptp(lengths, axis=0)) < 0.006, name
    hand_len = np.linalg.norm(hand_skeleton.HAND.local_keypoints(np.zeros(4), 0.0, 0.0)[12])
    assert 0.18 < hand_len < 0.21


def test_wrist_reachability_box(demos):
    for name, d in demos.items():
        horiz = np.linalg.norm(d.wrist[:, :2] - ROBOT_BASE_POSITION[:2], axis=1)
        assert 0.25 <= horiz.min() and horiz.max() <= 0.65, (name, horiz.min(), horiz.max())
        assert 0.03 <= d.wrist[:, 2].min() and d.wrist[:, 2].max() <= 0.55, name
        assert np.all(np.abs(d.object_pose[0, :2]) <= 0.12), name
        assert np.min(d.keypoints[..., 2]) > 0.0, name
        # approach from 7-15 cm away (generator /2: a short approach keeps the robot inside its action bounds)
        start = np.linalg.norm(d.wrist[0] - d.wrist[d.provenance["pregrasp_frame"]])
        assert 0.06 < start < 0.15, (name, start)


def test_wrist_quat_matches_keypoint_convention(demos):
    d = demos["sugar_pose2"]
    r = quat_to_matrix_np(d.wrist_quat)
    x = d.keypoints[:, 9] - d.keypoints[:, 0]
    assert np.min(np.sum(r[:, :, 0] * x / np.linalg.norm(x, axis=1, keepdims=True), axis=1)) > 0.9999
    # palm normal points toward the object at the grasp
    g = d.provenance["grasp_frame"]
    to_obj = d.object_pose[g, :3] - d.keypoints[g, 9]
    assert np.dot(r[g, :, 1], to_obj) > 0
    # thumb side is +z
    assert np.dot(r[g, :, 2], d.keypoints[g, 1] - d.keypoints[g, 17]) > 0


def test_jitter_present_but_small():
    """(Determinism: test_shipped_files_are_byte_identical_to_regeneration regenerates every demo.)"""
    a = load_demo("sugar_pose1")
    v = np.diff(a.keypoints[:20], axis=0)
    assert 0 < np.std(np.diff(v, axis=0)) < 0.002


def test_load_demo_errors(tmp_path):
    with pytest.raises(DemoError) as e:
        load_demo("no_such_demo")
    assert "mustard_pose1" in str(e.value) and "\n" not in str(e.value)
    with pytest.raises(DemoError, match="not found"):
        load_demo(tmp_path / "missing.npz")
    bad = tmp_path / "bad.npz"
    bad.write_bytes((DATA_DIR / "sugar_pose1.npz").read_bytes()[:500])
    with pytest.raises(DemoError) as e:
        load_demo(bad)
    assert "\n" not in str(e.value)
    d = load_demo("sugar_pose1")
    d.save(tmp_path / "copy.npz")
    assert isinstance(load_demo(tmp_path / "copy.npz"), HumanDemo)
    with pytest.raises(DemoError, match="unknown synthetic demo"):
        syn.generate_demo("nope")


def test_cli_show_plot_check(tmp_path, capsys):
    assert cli(["show", "bleach_lying"]) == 0
    out = capsys.readouterr().out.strip()
    assert out.count("\n") == 0 and "bleach_lying" in out and "synthetic" in out
    assert cli(["plot", "cracker_pose1", "--out", str(tmp_path / "p.png")]) == 0
    assert (tmp_path / "p.png").stat().st_size > 10_000
    assert cli(["show", "nope"]) == 2
    assert cli(["generate", "--check", "sugar_pose1"]) == 0
