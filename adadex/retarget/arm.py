"""Closed-loop IK (CLIK) of the xArm7 so the Ability `base` link follows a sequence of world poses.

Damped least squares on the SE(3) log error expressed in the base frame (the Pinocchio CLIK recipe),
a null-space pull toward the rest configuration for the one redundant DoF, joint limits clipped each
step, warm start frame to frame. The first frame starts from ArmSettings.rest.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from adadex.optional import optional_import
from adadex.retarget.kinematics import robot_kinematics

pin = optional_import("pinocchio", "building robot references (retargeting)", "pin")

# Project choice (found by IK, checked by FK): hand base at world (-0.17, -0.10, 0.15) m with the
# fingers pointing forward (+x), the palm facing +y and the thumb up: the side-wrap approach pose of
# the demos, elbow up, every pitch joint >= 0.5 rad from its limits. The brief's suggestion
# (0, -0.4, 0, 0.5, 0, 0.9, -3.0) points the fingers straight down (palm +x), a top-down pose.
REST_ARM_Q: tuple[float, ...] = (0.0, 0.3, -0.3, 0.55, 2.85, 1.35, -1.4)
# Extra first-frame IK seeds (the solution with the widest pitch-joint margin wins): a top-down pose
# and palm-down variants, so pinch and lying-object demos do not start from a far branch.
EXTRA_SEEDS: tuple[tuple[float, ...], ...] = (
    (0.0, -0.4, 0.0, 0.5, 0.0, 0.9, -3.0),
    (0.0, 0.2, 0.0, 0.9, 3.0, 0.3, 3.0),
    (0.0, -0.1, 0.0, 0.9, 0.0, 1.0, 0.0),
    (-1.2, 0.3, 1.2, 0.9, -2.8, 0.3, 2.6),
    (0.3, 0.3, -0.6, 0.55, 2.9, 1.35, -1.3),
)


@dataclass(frozen=True)
class ArmSettings:
    rest: tuple[float, ...] = REST_ARM_Q
    seeds: tuple[tuple[float, ...], ...] = EXTRA_SEEDS
    damping: float = 1e-6  # DLS damping added to J J^T
    gain: float = 1.0  # step = gain * DLS solution
    max_step: float = 0.3  # rad, per iteration, per joint
    nullspace_gain: float = 0.05  # pull toward `rest` in the null space of the base task
    tol_pos: float = 1e-5  # m
    tol_rot: float = 1e-5  # rad
    max_iters: int = 100  # per frame (warm started)
    max_iters_first: int = 1000  # first frame (from rest)


@dataclass
class ArmResult:
    q: np.ndarray  # [T, 7] ARM_JOINTS
    err_pos: np.ndarray  # [T] m
    err_rot: np.ndarray  # [T] rad
    iters: int


def pose_error(T_cur: pin.SE3, T_des: pin.SE3) -> tuple[float, float]:
    """Position (m) and rotation (rad) distance between two SE3 poses."""
    pos = float(np.linalg.norm(T_cur.translation - T_des.translation))
    rot = float(np.linalg.norm(pin.log3(T_cur.rotation.T @ T_des.rotation)))
    return pos, rot


def clik(T_des: pin.SE3, q0: np.ndarray, s: ArmSettings, max_iters: int) -> tuple[np.ndarray, float, float, int]:
    k = robot_kinematics()
    lo, hi = k.arm_lower, k.arm_upper
    rest = np.asarray(s.rest, dtype=np.float64)
    q = np.clip(np.asarray(q0, dtype=np.float64).copy(), lo, hi)
    best = (q.copy(), np.inf, np.inf)
    it = 0
    for it in range(1, max_iters + 1):  # noqa: B007
        T_cur, J = k.arm_base_jacobian(q)
        iMd = T_cur.actInv(T_des)
        err = pin.log6(iMd).vector  # in the current base frame
        ep, er = pose_error(T_cur, T_des)
        if ep + er < best[1] + best[2]:
            best = (q.copy(), ep, er)
        if ep < s.tol_pos and er < s.tol_rot:
            break
        Jl = -pin.Jlog6(iMd.inverse()) @ J
        JJt = Jl @ Jl.T + s.damping * np.eye(6)
        v = -Jl.T @ np.linalg.solve(JJt, err)
        if s.nullspace_gain > 0:
            Jpinv = Jl.T @ np.linalg.inv(JJt)
            N = np.eye(7) - Jpinv @ Jl
            v += N @ (s.nullspace_gain * (rest - q))
        dq = s.gain * v
        m = np.max(np.abs(dq))
        if m > s.max_step:
            dq *= s.max_step / m
        q = np.clip(q + dq, lo, hi)
    return best[0], best[1], best[2], it


def _pitch_margin(q: np.ndarray) -> float:
    k = robot_kinematics()
    i = [1, 3, 5]
    return float(np.min(np.minimum(q[i] - k.arm_lower[i], k.arm_upper[i] - q[i])))


def conditioning(q: np.ndarray) -> float:
    """Smallest singular value of the 6x7 base Jacobian, rotation rows scaled by 0.1 m
    (0 at a singularity, e.g. joint2 = 0 aligns joints 1 and 3)."""
    _, J = robot_kinematics().arm_base_jacobian(q)
    J = J.copy()
    J[3:] *= 0.1
    return float(np.linalg.svd(J, compute_uv=False)[-1])


def first_frame(T_des: pin.SE3, s: ArmSettings) -> tuple[np.ndarray, float, float, int]:
    """IK of the first frame from the rest pose and the extra seeds: among the converged solutions
    (within 10x the tolerance) with >= 0.2 rad margin on the pitch joints 2, 4, 6, the best conditioned
    (farthest from a singularity); if none, the smallest residual."""
    k = robot_kinematics()
    best, best_key, total = None, None, 0
    for seed in (s.rest,) + tuple(s.seeds):
        q, ep, er, it = clik(T_des, np.asarray(seed), s, s.max_iters_first)
        total += it
        # wrap the +-2 pi joints into [-pi, pi] (same pose, farthest from their limits)
        wide = (k.arm_upper - k.arm_lower) > 4 * np.pi - 1e-6
        q = np.where(wide, (q + np.pi) % (2 * np.pi) - np.pi, q)
        ok = ep < 10 * s.tol_pos and er < 10 * s.tol_rot
        if ok and _pitch_margin(q) >= 0.2:
            key = (0, -conditioning(q))
        elif ok:
            key = (1, -_pitch_margin(q))
        else:
            key = (2, ep + er)
        if best_key is None or key < best_key:
            best, best_key = (q, ep, er), key
    return best[0], best[1], best[2], total


def solve_arm(base_pos: np.ndarray, base_rot: np.ndarray, settings: ArmSettings | None = None) -> ArmResult:
    """IK for a [T] sequence of hand-base poses (positions [T, 3], rotations [T, 3, 3], world frame)."""
    s = settings or ArmSettings()
    T = base_pos.shape[0]
    Q = np.empty((T, 7))
    ep = np.empty(T)
    er = np.empty(T)
    q, ep[0], er[0], total = first_frame(pin.SE3(base_rot[0], base_pos[0]), s)
    Q[0] = q
    # the null-space pull keeps the redundant DoF near the first frame's solution from here on
    s_track = replace(s, rest=tuple(q))
    for t in range(1, T):
        T_des = pin.SE3(base_rot[t], base_pos[t])
        q, ep[t], er[t], it = clik(T_des, q, s_track, s.max_iters)
        Q[t] = q
        total += it
    return ArmResult(q=Q, err_pos=ep, err_rot=er, iters=total)
