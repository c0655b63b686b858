"""Pinocchio kinematics of the xArm7 + Ability hand, addressed by joint *name*.

Three models are built from the one URDF (adadex.robot.urdf_path()):

- the full 17-DoF model (7 arm + 10 hand joints; Pinocchio treats the 4 mimic joints as free ones),
- a hand model (arm locked) for fingertip positions in the hand `base` frame, with Jacobians with
  respect to the 6 *actuated* hand values (mimic chain rule applied here),
- an arm model (hand locked) for the arm IK of the `base` link.

World frame = the table frame: Pinocchio's root (`link_base`) sits at adadex.robot.ROBOT_BASE_POSITION
with identity rotation (the arm faces +x). Quaternions are returned wxyz.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from adadex.geometry import matrix_to_quat_eigen_np, quat_to_matrix_np
from adadex.optional import optional_import
from adadex.robot import (
    ARM_JOINTS,
    FINGER_Q1_CAP,
    FINGERTIP_LINKS,
    HAND_ACTUATED,
    HAND_BASE_LINK,
    HAND_JOINTS,
    MIMIC_MULTIPLIER,
    REFERENCE_JOINTS,
    ROBOT_BASE_POSITION,
    expand_hand,
    urdf_path,
)

pin = optional_import("pinocchio", "building robot references (retargeting)", "pin")


# The rotation helpers live in adadex.geometry; these two names stay because adadex.retarget.build and
# the tests import them from here. The matrix -> quaternion one is Pinocchio's algorithm (bit for bit),
# as the shipped references were built with pin.Quaternion.
quat_wxyz_from_matrix = matrix_to_quat_eigen_np
matrix_from_quat_wxyz = quat_to_matrix_np


def pose_to_se3(pose7: np.ndarray) -> pin.SE3:
    pose7 = np.asarray(pose7, dtype=np.float64)
    return pin.SE3(quat_to_matrix_np(pose7[3:]), pose7[:3].copy())


def se3_to_pose(T: pin.SE3) -> np.ndarray:
    return np.concatenate([T.translation, matrix_to_quat_eigen_np(T.rotation)])


def hand_bounds() -> tuple[np.ndarray, np.ndarray]:
    """Lower/upper bounds of the 6 actuated hand values (HAND_ACTUATED order), finger flexors capped."""
    k = robot_kinematics()
    lo = np.array([k.lower[REFERENCE_JOINTS.index(n)] for n in HAND_ACTUATED])
    hi = np.array([k.upper[REFERENCE_JOINTS.index(n)] for n in HAND_ACTUATED])
    hi[2:] = np.minimum(hi[2:], FINGER_Q1_CAP)
    return lo, hi


class RobotKinematics:
    """Loaded once per process (see robot_kinematics())."""

    def __init__(self) -> None:
        full = pin.buildModelFromUrdf(str(urdf_path()))
        self.model = full
        self.data = full.createData()
        # q index (in the full model) of each REFERENCE_JOINTS entry; all joints are 1-DoF revolute.
        self.ref_q_idx = np.array([full.joints[full.getJointId(n)].idx_q for n in REFERENCE_JOINTS])
        self.lower = full.lowerPositionLimit[self.ref_q_idx].copy()
        self.upper = full.upperPositionLimit[self.ref_q_idx].copy()
        self.world_offset = pin.SE3(np.eye(3), np.asarray(ROBOT_BASE_POSITION, dtype=np.float64))
        self.base_fid = full.getFrameId(HAND_BASE_LINK)
        self.tip_fids = [full.getFrameId(n) for n in FINGERTIP_LINKS]

        # Hand model: arm locked at zero; fingertips are read relative to the base frame.
        q0 = pin.neutral(full)
        arm_ids = [full.getJointId(n) for n in ARM_JOINTS]
        hand_ids = [full.getJointId(n) for n in HAND_JOINTS]
        self.hand_model = pin.buildReducedModel(full, arm_ids, q0)
        self.hand_data = self.hand_model.createData()
        hm = self.hand_model
        self.hand_q_idx = np.array([hm.joints[hm.getJointId(n)].idx_q for n in HAND_JOINTS])  # HAND_JOINTS -> q
        self.hand_v_idx = np.array([hm.joints[hm.getJointId(n)].idx_v for n in HAND_JOINTS])
        self.hand_base_fid = hm.getFrameId(HAND_BASE_LINK)
        self.hand_tip_fids = [hm.getFrameId(n) for n in FINGERTIP_LINKS]
        pin.framesForwardKinematics(hm, self.hand_data, pin.neutral(hm))
        self._hand_base0 = self.hand_data.oMf[self.hand_base_fid].copy()
        # d(HAND_JOINTS 10) / d(HAND_ACTUATED 6): the mimic chain rule.
        C = np.zeros((10, 6))
        C[0, 0] = C[1, 1] = 1.0
        for i in range(4):
            C[2 + 2 * i, 2 + i] = 1.0
            C[3 + 2 * i, 2 + i] = MIMIC_MULTIPLIER
        self.mimic_jac = C

        # Arm model: hand locked (the base link does not depend on the hand joints).
        self.arm_model = pin.buildReducedModel(full, hand_ids, q0)
        self.arm_data = self.arm_model.createData()
        am = self.arm_model
        self.arm_q_idx = np.array([am.joints[am.getJointId(n)].idx_q for n in ARM_JOINTS])
        self.arm_base_fid = am.getFrameId(HAND_BASE_LINK)
        self.arm_lower = am.lowerPositionLimit[self.arm_q_idx].copy()
        self.arm_upper = am.upperPositionLimit[self.arm_q_idx].copy()

    # ---------------------------------------------------------------- hand (floating, base frame)
    def hand_tips_local(self, actuated: np.ndarray, jacobian: bool = True):
        """Fingertip positions [5, 3] in the hand base frame and d/d(actuated) [5, 3, 6]."""
        hm, hd = self.hand_model, self.hand_data
        q = np.zeros(hm.nq)
        q[self.hand_q_idx] = expand_hand(actuated)
        Rb = self._hand_base0.rotation
        pb = self._hand_base0.translation
        if jacobian:
            pin.computeJointJacobians(hm, hd, q)
            pin.updateFramePlacements(hm, hd)
        else:
            pin.framesForwardKinematics(hm, hd, q)
        P = np.empty((5, 3))
        J = np.empty((5, 3, 6)) if jacobian else None
        for i, fid in enumerate(self.hand_tip_fids):
            P[i] = Rb.T @ (hd.oMf[fid].translation - pb)
            if jacobian:
                # [3, 10]: the HAND_JOINTS columns
                Jw = pin.getFrameJacobian(hm, hd, fid, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)[:3][:, self.hand_v_idx]
                J[i] = Rb.T @ Jw @ self.mimic_jac
        return P, J

    # ---------------------------------------------------------------- full robot (world frame)
    def full_q(self, qpos17: np.ndarray) -> np.ndarray:
        q = np.zeros(self.model.nq)
        q[self.ref_q_idx] = qpos17
        return q

    def fk(self, qpos17: np.ndarray) -> tuple[pin.SE3, list[pin.SE3]]:
        """World pose of the hand base and of the 5 fingertip links for one REFERENCE_JOINTS vector."""
        pin.framesForwardKinematics(self.model, self.data, self.full_q(qpos17))
        base = self.world_offset * self.data.oMf[self.base_fid]
        tips = [self.world_offset * self.data.oMf[f] for f in self.tip_fids]
        return base, tips

    # ---------------------------------------------------------------- arm
    def arm_base_pose(self, arm_q: np.ndarray) -> pin.SE3:
        q = np.zeros(self.arm_model.nq)
        q[self.arm_q_idx] = arm_q
        pin.framesForwardKinematics(self.arm_model, self.arm_data, q)
        return self.world_offset * self.arm_data.oMf[self.arm_base_fid]

    def arm_base_jacobian(self, arm_q: np.ndarray) -> tuple[pin.SE3, np.ndarray]:
        """Base pose (world) and its LOCAL 6x7 Jacobian (columns in ARM_JOINTS order)."""
        am, ad = self.arm_model, self.arm_data
        q = np.zeros(am.nq)
        q[self.arm_q_idx] = arm_q
        pin.computeJointJacobians(am, ad, q)
        pin.updateFramePlacements(am, ad)
        J = pin.getFrameJacobian(am, ad, self.arm_base_fid, pin.ReferenceFrame.LOCAL)
        v_idx = [am.joints[am.getJointId(n)].idx_v for n in ARM_JOINTS]
        return self.world_offset * ad.oMf[self.arm_base_fid], J[:, v_idx]


@lru_cache(maxsize=1)
def robot_kinematics() -> RobotKinematics:
    return RobotKinematics()
