"""Reference building: cache hit/miss, one-line errors on bad input, pre-grasp rule, shipped references."""

import numpy as np
import pytest

from adadex.demos.human_demo import DemoError
from adadex.retarget import ReferenceError, RobotReference, load_reference
from adadex.retarget.build import (
    RetargetSettings,
    build_cached,
    demo_from_robot,
    demo_names,
    example_robot_motion,
    load_kinematic_reference,
    pregrasp_index,
    reference_path,
)
from adadex.retarget.smoothing import SmoothSettings


@pytest.fixture(scope="module")
def demo_file(tmp_path_factory):
    d = demo_from_robot(example_robot_motion(24), name="cache_demo")
    path = tmp_path_factory.mktemp("demo") / "cache_demo.npz"
    d.save(path)
    return path


def test_cache_hit_and_miss(demo_file, tmp_path):
    out = tmp_path / "ref.npz"
    ref, cached = build_cached(demo_file, out=out)
    assert not cached and out.exists()
    again, cached = build_cached(demo_file, out=out)
    assert cached
    np.testing.assert_array_equal(again.qpos, ref.qpos)
    assert again.provenance["cache_key"] == ref.provenance["cache_key"]
    # other settings -> miss (and the key changes)
    other = RetargetSettings(smooth=SmoothSettings(cutoff_hz=6.0))
    ref2, cached = build_cached(demo_file, settings=other, out=out)
    assert not cached and ref2.provenance["cache_key"] != ref.provenance["cache_key"]
    assert ref2.provenance["settings"]["smooth"]["cutoff_hz"] == 6.0
    # forced rebuild
    _, cached = build_cached(demo_file, settings=other, out=out, force=True)
    assert not cached
    # a corrupt cache file is rebuilt, not trusted
    out.write_bytes(b"not an npz")
    _, cached = build_cached(demo_file, out=out)
    s = RetargetSettings()
    assert not cached and RobotReference.load(out).num_frames == round(23 * s.out_fps / 30.0) + 1  # resampled


def test_changed_demo_misses(demo_file, tmp_path):
    out = tmp_path / "ref.npz"
    build_cached(demo_file, out=out)
    d = demo_from_robot(example_robot_motion(24), name="cache_demo")
    d.keypoints[:, 8] += 0.001
    changed = tmp_path / "changed.npz"
    d.save(changed)
    _, cached = build_cached(changed, out=out)
    assert not cached


def test_bad_inputs_give_one_line_errors(tmp_path):
    bad = tmp_path / "corrupt.npz"
    bad.write_bytes(b"\x00garbage")
    with pytest.raises(DemoError) as e:
        build_cached(bad, out=tmp_path / "r.npz")
    assert "\n" not in str(e.value) and "corrupt.npz" in str(e.value)
    with pytest.raises(DemoError, match="not found"):
        build_cached(tmp_path / "missing.npz")
    d = demo_from_robot(example_robot_motion(10))
    kp = d.keypoints.copy()
    kp[3, 4, 1] = np.nan
    with pytest.raises(DemoError, match="NaN") as e:
        type(d)(d.name, d.object_id, kp, d.wrist_quat, d.object_pose, d.fps, d.provenance)
    assert "\n" not in str(e.value)
    d.keypoints[2, 8, 0] = np.inf  # corrupted after construction: build_reference re-validates
    from adadex.retarget import build_reference

    with pytest.raises(DemoError, match="NaN or inf"):
        build_reference(d)
    with pytest.raises(ReferenceError, match="no demo named"):
        load_reference("no_such_demo")
    with pytest.raises(ReferenceError, match="not found"):
        load_reference(tmp_path / "nothing.npz")


def test_pregrasp_rules():
    s = RetargetSettings()
    d = demo_from_robot(example_robot_motion(40))
    d.provenance["pregrasp_frame"] = 17
    assert pregrasp_index(d, s) == (17, "provenance")
    del d.provenance["pregrasp_frame"]
    d.object_pose[25:, 2] += np.linspace(0.0, 0.1, 15)  # object lifted from frame 26 on
    k, how = pregrasp_index(d, s)
    # first frame past 5 mm is 26 (7 mm/frame); minus one, minus the 0.3 s margin (9 frames at 30 fps)
    assert how == "object_motion" and k == 26 - 1 - round(s.pregrasp_margin_s * d.fps) == 16
    d.object_pose[:, :3] = d.object_pose[0, :3]
    k, how = pregrasp_index(d, s)
    assert how == "closest_fingertips" and 0 <= k < 40


SHIPPED = [n for n in demo_names() if reference_path(n).exists()]


# Known failures of the reference version 2 (issue 14, measured with `python -m adadex.retarget build-all`):
# the arm IK cannot reach the offset hand poses of these demos everywhere (max residual 10-60 mm). Strict:
# a fix makes these tests fail until the entry is removed.
IK_KNOWN_FAILURES = {"bleach_pose2", "cracker_pose1", "bleach_upper_middle", "bleach_lying"}


@pytest.mark.skipif(not SHIPPED, reason="no shipped references yet (python -m adadex.retarget build-all)")
@pytest.mark.parametrize("name", [pytest.param(n, marks=pytest.mark.xfail(strict=True, reason="IK residual, issue 14"))
                                  if n in IK_KNOWN_FAILURES else n for n in SHIPPED])
def test_shipped_reference_meets_acceptance(name):
    ref = load_kinematic_reference(name)  # the retargeting's output (rebuilt here if the shipped file is stale)
    assert ref.ik_err_pos.max() < 5e-3, f"{name}: IK residual {1e3 * ref.ik_err_pos.max():.2f} mm"
    assert np.degrees(ref.ik_err_rot.max()) < 2.0
    # fingertip error of the floating hand (the retargeting's own objective); the reference's error
    # afterwards also holds the deliberate closure squeeze (RetargetSettings.squeeze)
    assert ref.provenance["stats"]["floating_hand_tip_err_mean_mm"] < 30.0
    assert ref.provenance["pregrasp_rule"] == "provenance"
    assert ref.qpos[:, 9].max() <= 1.7 + 1e-12


def test_lift_onset_frame_is_where_the_object_first_rises():
    from dataclasses import replace

    ref = load_reference("sugar_pose1")
    k = ref.lift_onset_frame()
    z = ref.object_pose[:, 2]
    assert k is not None and z[k] > z[0] + 0.01 and np.all(z[:k] <= z[0] + 0.01)
    assert ref.lift_onset_frame(rise=1.0) is None  # never a metre up
    flat = replace(ref, object_pose=np.repeat(ref.object_pose[:1], ref.num_frames, axis=0))
    assert flat.lift_onset_frame() is None
