"""Minimum-jerk smoothing: endpoints kept, quadratics untouched, jitter removed without breaking limits."""

from dataclasses import replace

import numpy as np

from adadex.retarget.build import RetargetSettings, build_reference, demo_from_robot, example_robot_motion
from adadex.retarget.smoothing import SmoothSettings, max_jerk, min_jerk_smooth


def test_quadratic_unchanged_and_endpoints_fixed():
    t = np.linspace(0, 1, 50)[:, None]
    y = np.concatenate([1 + 2 * t - 3 * t**2, -t], axis=1)
    np.testing.assert_allclose(min_jerk_smooth(y, 30.0), y, atol=1e-9)
    rng = np.random.default_rng(0)
    z = y + rng.normal(scale=0.01, size=y.shape)
    s = min_jerk_smooth(z, 30.0)
    np.testing.assert_array_equal(s[[0, -1]], z[[0, -1]])
    assert max_jerk(s[5:-5], 30.0) < 0.1 * max_jerk(z, 30.0)
    assert np.abs(s - y).max() < np.abs(z - y).max()


def test_disabled_is_identity():
    y = np.random.default_rng(1).normal(size=(20, 3))
    np.testing.assert_array_equal(min_jerk_smooth(y, 30.0, SmoothSettings(enabled=False)), y)


def test_jittered_demo_keeps_bounded_jerk():
    q = example_robot_motion(45)
    # the smoothing itself, at the demo's rate (no resampling, no speed limits: those are tested elsewhere)
    at_demo_rate = RetargetSettings(out_fps=None, max_arm_speed=None, max_hand_speed=None, max_frame_dist=None)
    clean = build_reference(demo_from_robot(q), at_demo_rate)
    demo = demo_from_robot(q)
    rng = np.random.default_rng(0)
    demo.keypoints += rng.normal(scale=0.002, size=demo.keypoints.shape)  # 2 mm tracking jitter
    noisy = build_reference(demo, at_demo_rate)
    raw = build_reference(demo, replace(at_demo_rate, smooth=SmoothSettings(enabled=False)))
    j_clean = max_jerk(clean.qpos, clean.fps)
    j_noisy = max_jerk(noisy.qpos, noisy.fps)
    j_raw = max_jerk(raw.qpos, raw.fps)
    # measured (4 Hz cut-off): clean ~17, jittered ~385, jittered unsmoothed ~thousands (rad/s^3)
    assert j_clean < 50.0
    assert j_noisy < 800.0 and j_noisy < 0.15 * j_raw
    assert noisy.fingertip_err.mean() < 4e-3
    assert noisy.ik_err_pos.max() < 5e-3 and np.degrees(noisy.ik_err_rot.max()) < 2.0
