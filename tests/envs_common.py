"""Shared helpers for the env tests (no tests here): a synthetic RobotReference built from the sim's own FK."""

from __future__ import annotations

import numpy as np
import torch

from adadex.envs.agent import rest_qpos17
from adadex.retarget.reference import RobotReference
from adadex.robot import ARM_JOINTS, REFERENCE_JOINTS, expand_hand

OBJECT_POSE = {"box": [0.0, 0.0, 0.0875, 1, 0, 0, 0]}


def _quat_inv_apply(pose_obj: np.ndarray, pose: np.ndarray) -> np.ndarray:
    """pose (world) -> pose in the frame pose_obj (both pos + wxyz)."""
    import sapien

    po = sapien.Pose(p=pose_obj[:3], q=pose_obj[3:])
    pp = sapien.Pose(p=pose[:3], q=pose[3:])
    r = po.inv() * pp
    return np.concatenate([r.p, r.q])


def smooth_path(num_frames: int = 30, arm_delta=(0.0, 0.25, 0.0, 0.35, 0.0, -0.1, 0.0), finger_q1: float = 0.9,
                thumb=(-0.6, 0.5)) -> np.ndarray:
    """[T, 17] min-jerk path from the rest keyframe: arm offsets, then the hand closes partly (mimic-consistent)."""
    s = np.linspace(0, 1, num_frames)
    s = 10 * s**3 - 15 * s**4 + 6 * s**5
    q = np.tile(rest_qpos17(), (num_frames, 1))
    q[:, :7] += s[:, None] * np.asarray(arm_delta)[None]
    hand = np.zeros((num_frames, 6))
    c = np.clip((s - 0.5) * 2, 0, 1)  # hand closes in the second half
    hand[:, 0], hand[:, 1] = c * thumb[0], c * thumb[1]
    hand[:, 2:] = c[:, None] * finger_q1
    q[:, 7:] = expand_hand(hand)
    return q


def fk_reference(name: str = "sugar_pose1", object_id: str = "sugar", qpos: np.ndarray | None = None,
                 object_pose=None, pregrasp_index: int | None = None) -> RobotReference:
    """A RobotReference whose fingertip/hand poses are the sim's kinematics of `qpos` (object fixed)."""
    from adadex.envs import make_env

    qpos = smooth_path() if qpos is None else np.asarray(qpos, dtype=np.float64)
    t = qpos.shape[0]
    obj = np.asarray(object_pose if object_pose is not None else OBJECT_POSE["box"], dtype=np.float64)
    placeholder = RobotReference(
        name=name, object_id=object_id, qpos=qpos, fingertip_rel_obj=np.tile([0, 0, 0, 1, 0, 0, 0.0], (t, 5, 1)),
        hand_base_pose=np.tile([0, 0, 0, 1, 0, 0, 0.0], (t, 1)), object_pose=np.tile(obj, (t, 1)),
        pregrasp_index=t // 2 if pregrasp_index is None else pregrasp_index,
        fingertip_err=np.zeros(t), ik_err_pos=np.zeros(t), ik_err_rot=np.zeros(t), fps=30.0,
    )
    env = make_env(name, reference=placeholder)
    env.reset(seed=0)
    u = env.unwrapped
    tips = np.zeros((t, 5, 7))
    base = np.zeros((t, 7))
    for k in range(t):
        u.agent.robot.set_qpos(u.agent.qpos17_to_sapien(torch.tensor(qpos[k], dtype=torch.float32)))
        for i, link in enumerate(u.agent.tip_links):
            tips[k, i] = _quat_inv_apply(obj, link.pose.raw_pose[0].numpy().astype(np.float64))
        base[k] = u.agent.hand_base.pose.raw_pose[0].numpy()
    env.close()
    placeholder.fingertip_rel_obj = tips
    placeholder.hand_base_pose = base
    placeholder.validate()
    return placeholder


def arm_indices() -> list[int]:
    return [REFERENCE_JOINTS.index(j) for j in ARM_JOINTS]
