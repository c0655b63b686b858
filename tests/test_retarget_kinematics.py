"""Kinematics of the retargeting: FK against the URDF chain composed by hand, Jacobians, mimic rule."""

import xml.etree.ElementTree as ET

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from adadex.retarget.kinematics import (
    hand_bounds,
    matrix_from_quat_wxyz,
    quat_wxyz_from_matrix,
    robot_kinematics,
)
from adadex.robot import (
    FINGER_Q1_CAP,
    FINGERS,
    HAND_JOINTS,
    MIMIC_MULTIPLIER,
    MIMIC_OFFSET,
    REFERENCE_JOINTS,
    ROBOT_BASE_POSITION,
    expand_hand,
    urdf_path,
)


def _urdf_joints():
    root = ET.parse(urdf_path()).getroot()
    joints = {}
    for j in root.findall("joint"):
        o = j.find("origin")
        xyz = np.array([float(v) for v in o.get("xyz", "0 0 0").split()]) if o is not None else np.zeros(3)
        rpy = np.array([float(v) for v in o.get("rpy", "0 0 0").split()]) if o is not None else np.zeros(3)
        ax = j.find("axis")
        axis = np.array([float(v) for v in ax.get("xyz").split()]) if ax is not None else np.zeros(3)
        joints[j.find("child").get("link")] = (j.get("name"), j.find("parent").get("link"), xyz, rpy, axis, j.get("type"))
    return joints


def _chain_pose(link: str, values: dict[str, float], stop: str = "base") -> np.ndarray:
    """4x4 pose of `link` in `stop`, composing the URDF's joint origins and axis rotations by hand."""
    joints = _urdf_joints()
    T = np.eye(4)
    while link != stop:
        name, parent, xyz, rpy, axis, jtype = joints[link]
        A = np.eye(4)
        A[:3, :3] = Rotation.from_euler("xyz", rpy).as_matrix()  # URDF rpy: fixed-axis roll, pitch, yaw
        A[:3, 3] = xyz
        if jtype == "revolute":
            M = np.eye(4)
            M[:3, :3] = Rotation.from_rotvec(axis * values.get(name, 0.0)).as_matrix()
            A = A @ M
        T = A @ T
        link = parent
    return T


@pytest.mark.parametrize("actuated", [np.zeros(6), np.array([-1.2, 0.9, 0.4, 1.0, 1.5, 1.7])])
def test_fingertips_match_hand_composed_urdf_chain(actuated):
    k = robot_kinematics()
    P, _ = k.hand_tips_local(actuated, jacobian=False)
    vals = dict(zip(HAND_JOINTS, expand_hand(actuated)))
    for i, f in enumerate(FINGERS):
        expected = _chain_pose(f"{f}_tip", vals)[:3, 3]
        np.testing.assert_allclose(P[i], expected, atol=1e-9)


def test_full_fk_places_arm_base_and_matches_chain():
    k = robot_kinematics()
    q = np.zeros(17)
    q[:7] = [0.3, -0.4, 0.2, 0.9, -0.1, 1.1, -2.5]
    q[7:] = expand_hand([-0.5, 0.7, 0.2, 0.4, 0.6, 0.8])
    base, tips = k.fk(q)
    vals = dict(zip(REFERENCE_JOINTS, q))
    T_base = _chain_pose("base", vals, stop="link_base")
    np.testing.assert_allclose(base.translation, T_base[:3, 3] + ROBOT_BASE_POSITION, atol=1e-9)
    np.testing.assert_allclose(base.rotation, T_base[:3, :3], atol=1e-9)
    T_tip = T_base @ _chain_pose("index_tip", vals)
    np.testing.assert_allclose(tips[1].translation, T_tip[:3, 3] + ROBOT_BASE_POSITION, atol=1e-9)


def test_hand_jacobian_is_mimic_chain_rule_of_fk():
    k = robot_kinematics()
    a = np.array([-0.9, 0.8, 0.5, 0.9, 1.2, 0.3])
    P, J = k.hand_tips_local(a)
    eps = 1e-6
    for j in range(6):
        d = np.zeros(6)
        d[j] = eps
        num = (k.hand_tips_local(a + d, False)[0] - k.hand_tips_local(a - d, False)[0]) / (2 * eps)
        np.testing.assert_allclose(J[:, :, j], num, atol=1e-7)


def test_mimic_mapping_exact_and_bounds():
    a = np.array([-1.0, 1.0, 0.0, 0.5, 1.0, FINGER_Q1_CAP])
    h = expand_hand(a)
    for i in range(4):
        assert h[3 + 2 * i] == MIMIC_MULTIPLIER * h[2 + 2 * i] + MIMIC_OFFSET
    lo, hi = hand_bounds()
    np.testing.assert_allclose(lo, [-2.0943951, 0, 0, 0, 0, 0])
    np.testing.assert_allclose(hi, [0, 2.0943951] + [FINGER_Q1_CAP] * 4)
    assert expand_hand(hi)[3] <= 2.6586  # q2 stays inside its URDF limit at the cap


def test_quaternion_round_trip():
    R = Rotation.random(20, random_state=0).as_matrix()
    q = quat_wxyz_from_matrix(R)
    assert np.all(q[:, 0] >= 0)
    np.testing.assert_allclose(matrix_from_quat_wxyz(q), R, atol=1e-12)
    np.testing.assert_allclose(q, Rotation.from_matrix(R).as_quat()[:, [3, 0, 1, 2]] * np.sign(q[:, :1] * Rotation.from_matrix(R).as_quat()[:, 3:]), atol=1e-12)
