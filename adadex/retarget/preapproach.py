"""A pre-approach segment prepended to a reference, so the robot starts clear of every pose of the range. [ours]

The demo's first frame puts the hand a few cm from the object: at sigma = 1 an initial pose up to 5 cm / 30 deg
away can put the object inside the hand, which the env then drew again (docs/envs.md, "Initial poses inside the
robot"), so the test did not cover the paper's whole range. Here the robot starts at the first frame's hand pose
moved back (horizontally away from the object, `approach_frame` x) and up, and a straight Cartesian path with a
minimum-jerk timing of `steps` control steps brings the hand to the first frame, its fingers held at the first
frame's. Which move is the smallest one that clears the range is a simulation question
(adadex.envs.start_clearance, which writes the shipped files); this module is the kinematics only.

The segment keeps the demo's own timing behind it: a reference of the realtime schedule reaches its old frame 0
at the end of control step `steps`, so an episode needs `steps` more control steps (conf/start/preapproach.yaml).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, replace

import numpy as np
import pinocchio as pin

from adadex.retarget.arm import clik, pose_error
from adadex.retarget.edit import EDIT_IK, _smooth_step, _tip_corrections, approach_frame
from adadex.retarget.kinematics import pose_to_se3, robot_kinematics, se3_to_pose
from adadex.retarget.reference import ReferenceError, RobotReference

PREAPPROACH_VERSION = 1  # bump when the segment's construction changes (recorded in the provenance)


@dataclass(frozen=True)
class PreApproachSettings:
    """[ours] The pre-approach's duration, the clearance it must keep and the moves it may use."""

    # control steps (0.8 s at 20 Hz), the same for every env so every task's episode has one length: the longest
    # chosen move (bleach_pose1, about 0.3 rad on the largest arm joint) within max_arm_speed at a minimum-jerk peak
    steps: int = 16
    # m: the robot's links at least this far from the object at the start, at every pose of the grid below
    clearance: float = 0.01
    # the moves tried, m: back = away from the object (horizontal), lift = up; the smallest clearing one is used
    backs: tuple[float, ...] = tuple(round(0.02 * i, 2) for i in range(7))
    lifts: tuple[float, ...] = tuple(round(0.02 * i, 2) for i in range(13))
    # the range's poses checked (fractions of the xy and yaw ranges at sigma = 1): corners, edge middles, centre
    grid_xy: tuple[float, ...] = (-1.0, 0.0, 1.0)
    grid_yaw: tuple[float, ...] = (-1.0, -0.5, 0.0, 0.5, 1.0)
    # rad/s, the reference's arm speed limit (adadex.retarget.build.RetargetSettings.max_arm_speed)
    max_arm_speed: float = 0.8
    # Hz, the env's control rate (adadex.envs.spec.CONTROL_FREQ; a test keeps them in step: retargeting comes
    # before the env and does not import it)
    control_freq: int = 20

    def as_dict(self) -> dict:
        return asdict(self)


def offset_vector(ref: RobotReference, back: float, lift: float) -> np.ndarray:
    """World offset [3] of the start's hand base from frame 0's: `back` m away from the object, `lift` m up."""
    return approach_frame(ref) @ np.array([-float(back), 0.0, float(lift)])


def start_arm(ref: RobotReference, offset: np.ndarray) -> tuple[np.ndarray, float, float]:
    """Arm joints [7] whose hand base is frame 0's moved by `offset` (its rotation kept), warm started from frame 0;
    with the IK's position (m) and rotation (rad) residuals."""
    T0 = pose_to_se3(ref.hand_base_pose[0])
    q, ep, er, _ = clik(pin.SE3(T0.rotation, T0.translation + np.asarray(offset, float)), ref.qpos[0, :7], EDIT_IK,
                        EDIT_IK.max_iters_first)
    return q, float(ep), float(er)


def prepend_preapproach(ref: RobotReference, offset: np.ndarray, s: PreApproachSettings = PreApproachSettings(),
                        report: dict | None = None) -> RobotReference:
    """`ref` with `s.steps` control steps of pre-approach in front: frame k < N (N = steps x fps / s.control_freq)
    targets frame 0's hand base moved by (1 - m(k / N)) `offset` (m: minimum jerk), the hand's joints, the object's
    pose and the fingertip corrections of frame 0. `report` (the search's findings) goes into the provenance.
    ReferenceError (one line) when the reference is not on the realtime schedule, its frame rate is not a multiple
    of the control rate, the path is not reachable or it would be faster than s.max_arm_speed."""
    where = f"pre-approach of reference {ref.name!r}"
    if ref.provenance.get("schedule") != "realtime":
        raise ReferenceError(f"{where}: needs a reference on the realtime schedule (retarget version >= 2)")
    if "preapproach" in ref.provenance:
        raise ReferenceError(f"{where}: it has one already")
    control_freq = int(s.control_freq)
    per_step = ref.fps / control_freq
    if abs(per_step - round(per_step)) > 1e-9 or s.steps < 1:
        raise ReferenceError(f"{where}: fps {ref.fps} must be a multiple of the control rate {control_freq} Hz "
                             f"and steps >= 1 (got {s.steps})")
    n = int(round(per_step)) * int(s.steps)
    offset = np.asarray(offset, dtype=np.float64)
    T0 = pose_to_se3(ref.hand_base_pose[0])
    w = 1.0 - _smooth_step(np.arange(n) / n)  # 1 at the start, -> 0 at frame 0
    targets = [pin.SE3(T0.rotation, T0.translation + wk * offset) for wk in w]
    arm = np.empty((n, 7))
    q = ref.qpos[0, :7].copy()
    ik_pos, ik_rot = np.empty(n), np.empty(n)
    k = robot_kinematics()
    for i in range(n - 1, -1, -1):  # from frame 0 backwards: the IK stays on frame 0's branch
        q, _, _, _ = clik(targets[i], q, EDIT_IK, EDIT_IK.max_iters_first)
        arm[i] = q
    qpos = np.concatenate([arm, np.repeat(ref.qpos[:1, 7:], n, axis=0)], axis=1)
    speed = np.abs(np.diff(np.concatenate([arm, ref.qpos[:1, :7]]), axis=0)).max() * ref.fps
    if speed > s.max_arm_speed + 1e-9:
        raise ReferenceError(f"{where}: the offset {np.round(offset, 3).tolist()} m needs {speed:.2f} rad/s on an arm joint "
                             f"in {s.steps} steps, above max_arm_speed {s.max_arm_speed}: give it more steps")
    corr = _tip_corrections(ref)
    obj = pose_to_se3(ref.object_pose[0]).inverse()
    base_pose, tips_rel = np.empty((n, 7)), np.empty((n, 5, 7))
    for i in range(n):
        base, tips = k.fk(qpos[i])
        base_pose[i] = se3_to_pose(base)
        ik_pos[i], ik_rot[i] = pose_error(base, targets[i])
        for j, tip in enumerate(tips):
            tips_rel[i, j] = se3_to_pose(obj * (tip if corr is None else tip * corr[0][j]))
    if float(ik_pos.max()) > 2e-3 or float(ik_rot.max()) > 0.02:
        raise ReferenceError(f"{where}: the path from offset {np.round(offset, 3).tolist()} m is not reachable "
                             f"(IK residual {1e3 * ik_pos.max():.1f} mm / {np.degrees(ik_rot.max()):.1f} deg)")
    prov = dict(ref.provenance)
    prov["preapproach"] = {"version": PREAPPROACH_VERSION, "steps": int(s.steps), "frames": n,
                           "offset_m": [round(float(v), 4) for v in offset], "max_arm_speed_rad_s": round(float(speed), 4),
                           "base_reference_hash": ref.content_hash(), "settings": s.as_dict(), **(report or {})}
    if "closure_index" in prov:
        prov["closure_index"] = int(prov["closure_index"]) + n
    cat = np.concatenate
    return replace(
        ref, qpos=cat([qpos, ref.qpos]), fingertip_rel_obj=cat([tips_rel, ref.fingertip_rel_obj]),
        hand_base_pose=cat([base_pose, ref.hand_base_pose]), object_pose=cat([np.repeat(ref.object_pose[:1], n, 0), ref.object_pose]),
        pregrasp_index=ref.pregrasp_index + n, fingertip_err=cat([np.repeat(ref.fingertip_err[:1], n), ref.fingertip_err]),
        ik_err_pos=cat([ik_pos, ref.ik_err_pos]), ik_err_rot=cat([ik_rot, ref.ik_err_rot]), provenance=prov)


def preapproach_steps(ref: RobotReference) -> int:
    """Control steps of the reference's pre-approach (0 without one)."""
    return int((ref.provenance.get("preapproach") or {}).get("steps", 0))


def stale_reason(path, base: RobotReference) -> str | None:
    """Why the pre-approach file `path` may not be used with the shipped reference `base` (it was built on
    another one, or has no pre-approach), or None."""
    ref = RobotReference.load(path)
    got = (ref.provenance.get("preapproach") or {}).get("base_reference_hash")
    if got is None:
        return f"{path} has no pre-approach segment"
    if got != base.content_hash():
        return (f"{path} was built on reference {got}, but {base.name!r} is now {base.content_hash()}: rebuild it with "
                f"`python -m adadex.envs.start_clearance {base.name}`")
    return None
