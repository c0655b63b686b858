"""Retargeting a demo whose wrist and fingertips come from robot FK recovers it; limits and IK hold."""

import numpy as np
import pytest

from adadex.retarget.build import build_reference, demo_from_robot, example_robot_motion
from adadex.retarget.hand import R_WRIST_TO_BASE
from adadex.retarget.kinematics import robot_kinematics
from adadex.robot import FINGER_Q1_CAP, HAND_JOINTS, mimic_q2


@pytest.fixture(scope="module")
def fk_case():
    q = example_robot_motion(40)
    demo = demo_from_robot(q)
    return q, demo, build_reference(demo)


def test_wrist_to_base_rotation_is_proper_and_matches_urdf_geometry():
    R = R_WRIST_TO_BASE
    np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-12)
    assert np.isclose(np.linalg.det(R), 1.0)
    k = robot_kinematics()
    open_tips, _ = k.hand_tips_local(np.zeros(6), jacobian=False)
    closed_tips, _ = k.hand_tips_local(np.array([0, 0, 1.0, 1.0, 1.0, 1.0]), jacobian=False)
    fingers_dir = open_tips[1:].mean(0) / np.linalg.norm(open_tips[1:].mean(0))
    # wrist x (toward the knuckles) -> base z: the fingers extend along it
    assert R.T @ np.array([1.0, 0, 0]) @ fingers_dir > 0.9  # wrist x expressed in base coords
    flex = (closed_tips[1:] - open_tips[1:]).mean(0)
    assert (R.T @ np.array([0, 1.0, 0])) @ flex > 0  # wrist y (palm normal): fingers curl toward it
    assert (R.T @ np.array([0, 0, 1.0])) @ open_tips[0] > 0.05  # wrist z: thumb side


def test_fk_demo_retargets_to_near_zero_error(fk_case):
    _, _, ref = fk_case
    assert ref.fingertip_err.max() < 2e-3
    assert ref.fingertip_err.mean() < 0.5e-3


def test_ik_residual_and_limits(fk_case):
    _, _, ref = fk_case
    assert ref.ik_err_pos.max() < 5e-3
    assert np.degrees(ref.ik_err_rot.max()) < 2.0
    k = robot_kinematics()
    assert np.all(ref.qpos >= k.lower - 1e-12) and np.all(ref.qpos <= k.upper + 1e-12)
    hand = ref.qpos[:, 7:]
    for i in range(4):
        q1 = hand[:, HAND_JOINTS.index(("index", "middle", "ring", "pinky")[i] + "_q1")]
        assert np.all(q1 <= FINGER_Q1_CAP + 1e-12)
        np.testing.assert_array_equal(hand[:, 3 + 2 * i], mimic_q2(hand[:, 2 + 2 * i]))


def test_object_relative_fingertips_consistent(fk_case):
    _, demo, ref = fk_case
    # the object is static with identity rotation in the FK demo: rel = world tip - object position
    k = robot_kinematics()
    _, tips = k.fk(ref.qpos[-1])
    np.testing.assert_allclose(ref.fingertip_rel_obj[-1, :, :3], np.array([t.translation for t in tips]) - demo.object_pose[-1, :3], atol=1e-9)
    np.testing.assert_allclose(np.linalg.norm(ref.fingertip_rel_obj[..., 3:], axis=-1), 1.0, atol=1e-9)


def test_unreachable_flexion_stays_capped():
    q = example_robot_motion(20)
    demo = demo_from_robot(q)
    # pull the index target deep into the palm: the flexor must stay at or below the cap
    demo.keypoints[:, 8] = demo.keypoints[:, 0] + 0.3 * (demo.keypoints[:, 8] - demo.keypoints[:, 0])
    ref = build_reference(demo)
    assert np.all(ref.qpos[:, 9] <= FINGER_Q1_CAP + 1e-12)
    assert np.all(np.isfinite(ref.qpos))
