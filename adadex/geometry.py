"""Rotation maths for the whole project, in one place: quaternions (wxyz), rotation matrices, axis-angle.

Every helper exists as `<name>_np` (numpy, float64 unless given otherwise) and, where a torch caller
needs it, `<name>_torch` (batched over leading dims, on the inputs' device and dtype). Quaternions are
wxyz everywhere (DESIGN.md section 9); a rotation matrix's columns are the rotated frame's axes.

Several numpy formulas are written in a fixed operation order on purpose: the shipped demos and robot
references are checked to rebuild byte-identical, so a helper here must give the exact floats the code
it replaced gave. Do not "simplify" one without rebuilding them (tests/test_demos_synthetic.py,
tests/test_retarget_build.py).

The env's CPU fast path (adadex.envs.state_fetch: constant product tables) is a performance device, not a
second formula set, and stays there.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch

# ================================================================================================
# numpy


def skew_np(v: np.ndarray) -> np.ndarray:
    """[3] -> [3, 3] cross-product matrix K with K @ u = v x u."""
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


def rodrigues_np(unit_axis: np.ndarray, angle: float) -> np.ndarray:
    """Rotation by `angle` about an axis already of unit length (not re-normalised here)."""
    k = skew_np(unit_axis)
    return np.eye(3) + np.sin(angle) * k + (1.0 - np.cos(angle)) * (k @ k)


def axis_angle_to_matrix_np(axis: np.ndarray | tuple, angle: float) -> np.ndarray:
    """Rotation by `angle` (rad) about `axis` (any length, normalised here)."""
    a = np.asarray(axis, dtype=np.float64)
    return rodrigues_np(a / np.linalg.norm(a), angle)


def rot_z_np(angle: float) -> np.ndarray:
    """Rotation about world z (yaw)."""
    return axis_angle_to_matrix_np((0.0, 0.0, 1.0), angle)


def rotvec_to_matrix_np(v: np.ndarray) -> np.ndarray:
    """Rotation vector (axis * angle) -> [3, 3]; identity below 1e-15 rad."""
    n = float(np.linalg.norm(v))
    return np.eye(3) if n < 1e-15 else axis_angle_to_matrix_np(v / n, n)


def matrix_to_rotvec_np(r: np.ndarray) -> np.ndarray:
    """[3, 3] -> rotation vector with angle in [0, pi] (via the w >= 0 quaternion)."""
    q = matrix_to_quat_np(r)
    if q[0] < 0:
        q = -q
    s = np.linalg.norm(q[1:])
    if s < 1e-15:
        return np.zeros(3)
    return q[1:] / s * 2.0 * np.arctan2(s, q[0])


def slerp_matrix_np(r0: np.ndarray, r1: np.ndarray, u: float) -> np.ndarray:
    """Geodesic interpolation r0 -> r1 at u in [0, 1] (r0 at 0, r1 at 1), on matrices."""
    return r0 @ rotvec_to_matrix_np(u * matrix_to_rotvec_np(r0.T @ r1))


def quat_to_matrix_np(q: np.ndarray) -> np.ndarray:
    """[..., 4] wxyz (any non-zero norm, normalised here) -> [..., 3, 3]."""
    q = np.asarray(q, dtype=np.float64)
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    return np.stack(
        [
            np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
            np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
            np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1),
        ],
        -2,
    )


def matrix_to_quat_np(r: np.ndarray) -> np.ndarray:
    """[..., 3, 3] rotation matrices -> [..., 4] unit wxyz with w >= 0 (Shepperd's branches, normalised).

    The one used for demos and deployment; see matrix_to_quat_eigen_np for the references' variant.
    """
    r = np.asarray(r, dtype=np.float64)
    m = r.reshape(-1, 3, 3)
    out = np.empty((m.shape[0], 4))
    for i, a in enumerate(m):
        tr = a[0, 0] + a[1, 1] + a[2, 2]
        if tr > 0:
            s = 2.0 * np.sqrt(tr + 1.0)
            q = (0.25 * s, (a[2, 1] - a[1, 2]) / s, (a[0, 2] - a[2, 0]) / s, (a[1, 0] - a[0, 1]) / s)
        elif a[0, 0] > a[1, 1] and a[0, 0] > a[2, 2]:
            s = 2.0 * np.sqrt(1.0 + a[0, 0] - a[1, 1] - a[2, 2])
            q = ((a[2, 1] - a[1, 2]) / s, 0.25 * s, (a[0, 1] + a[1, 0]) / s, (a[0, 2] + a[2, 0]) / s)
        elif a[1, 1] > a[2, 2]:
            s = 2.0 * np.sqrt(1.0 + a[1, 1] - a[0, 0] - a[2, 2])
            q = ((a[0, 2] - a[2, 0]) / s, (a[0, 1] + a[1, 0]) / s, 0.25 * s, (a[1, 2] + a[2, 1]) / s)
        else:
            s = 2.0 * np.sqrt(1.0 + a[2, 2] - a[0, 0] - a[1, 1])
            q = ((a[1, 0] - a[0, 1]) / s, (a[0, 2] + a[2, 0]) / s, (a[1, 2] + a[2, 1]) / s, 0.25 * s)
        q = np.asarray(q)
        q = q / np.linalg.norm(q)
        out[i] = -q if q[0] < 0 else q
    return out.reshape(r.shape[:-2] + (4,))


def matrix_to_quat_eigen_np(r: np.ndarray) -> np.ndarray:
    """[..., 3, 3] -> [..., 4] wxyz with w >= 0, float for float what `pinocchio.Quaternion(R)` gives.

    Eigen's algorithm (largest-diagonal branch, no renormalisation, trace summed as
    m00 + (m11 + m22)). The robot references were built with Pinocchio's conversion, and they must
    rebuild bit-identical, so this one is kept apart from matrix_to_quat_np.
    """
    r = np.asarray(r, dtype=np.float64)
    flat = r.reshape(-1, 3, 3)
    out = np.empty((flat.shape[0], 4))
    for n, m in enumerate(flat):
        q = np.empty(4)
        t = m[0, 0] + (m[1, 1] + m[2, 2])
        if t > 0:
            t = np.sqrt(t + 1.0)
            q[0] = 0.5 * t
            t = 0.5 / t
            q[1] = (m[2, 1] - m[1, 2]) * t
            q[2] = (m[0, 2] - m[2, 0]) * t
            q[3] = (m[1, 0] - m[0, 1]) * t
        else:
            i = 0
            if m[1, 1] > m[0, 0]:
                i = 1
            if m[2, 2] > m[i, i]:
                i = 2
            j, k = (i + 1) % 3, (i + 2) % 3
            t = np.sqrt(m[i, i] - m[j, j] - m[k, k] + 1.0)
            q[1 + i] = 0.5 * t
            t = 0.5 / t
            q[0] = (m[k, j] - m[j, k]) * t
            q[1 + j] = (m[j, i] + m[i, j]) * t
            q[1 + k] = (m[k, i] + m[i, k]) * t
        out[n] = q if q[0] >= 0 else -q
    return out.reshape(r.shape[:-2] + (4,))


def quat_continuous_np(q: np.ndarray) -> np.ndarray:
    """Flip signs so consecutive quaternions [T, 4] lie in the same hemisphere (q and -q are one rotation)."""
    q = np.array(q, dtype=np.float64)
    for t in range(1, len(q)):
        if np.dot(q[t], q[t - 1]) < 0:
            q[t] = -q[t]
    return q


def quat_normalize_np(q: np.ndarray) -> np.ndarray:
    q = np.asarray(q, dtype=np.float64)
    return q / np.maximum(np.linalg.norm(q, axis=-1, keepdims=True), 1e-12)


def quat_conjugate_np(q: np.ndarray) -> np.ndarray:
    """The inverse rotation of a unit quaternion."""
    q = np.asarray(q, dtype=np.float64)
    return np.concatenate([q[..., :1], -q[..., 1:]], axis=-1)


def quat_mul_np(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product a * b (wxyz): apply b first, then a."""
    a, b = np.broadcast_arrays(np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64))
    aw, ax, ay, az = np.moveaxis(a, -1, 0)
    bw, bx, by, bz = np.moveaxis(b, -1, 0)
    return np.stack(
        [
            aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
        ],
        axis=-1,
    )


def quat_apply_np(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Rotate vectors v [..., 3] by unit quaternions q [..., 4]."""
    q, v = np.asarray(q, dtype=np.float64), np.asarray(v, dtype=np.float64)
    w, u = q[..., :1], q[..., 1:]
    t = 2.0 * np.cross(u, v)
    return v + w * t + np.cross(u, t)


def quat_angle_np(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Rotation angle in [0, pi] between orientations a and b; q and -q count as equal."""
    d = quat_mul_np(quat_conjugate_np(quat_normalize_np(a)), quat_normalize_np(b))
    return 2.0 * np.arctan2(np.linalg.norm(d[..., 1:], axis=-1), np.abs(d[..., 0]))


def quat_from_axis_angle_np(axis: Any, angle: Any) -> np.ndarray:
    """[..., 3] axis (any length), [...] angle (rad) -> [..., 4] wxyz."""
    axis = np.asarray(axis, dtype=np.float64)
    axis = axis / np.maximum(np.linalg.norm(axis, axis=-1, keepdims=True), 1e-12)
    half = 0.5 * np.asarray(angle, dtype=np.float64)[..., None]
    return np.concatenate([np.cos(half), axis * np.sin(half)], axis=-1)


# ================================================================================================
# torch


def quat_normalize_torch(q: torch.Tensor) -> torch.Tensor:
    return q / q.norm(dim=-1, keepdim=True).clamp_min(1e-12)


def quat_conjugate_torch(q: torch.Tensor) -> torch.Tensor:
    """The inverse rotation of a unit quaternion."""
    return torch.cat([q[..., :1], -q[..., 1:]], dim=-1)


def quat_mul_torch(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """Hamilton product a * b (wxyz): apply b first, then a."""
    aw, ax, ay, az = a.unbind(-1)
    bw, bx, by, bz = b.unbind(-1)
    return torch.stack(
        [
            aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
        ],
        dim=-1,
    )


def quat_apply_torch(q: torch.Tensor, v: torch.Tensor) -> torch.Tensor:
    """Rotate vectors v [..., 3] by unit quaternions q [..., 4]."""
    w = q[..., :1]
    u = q[..., 1:]
    t = 2.0 * torch.cross(u, v, dim=-1)
    return v + w * t + torch.cross(u, t, dim=-1)


def quat_angle_torch(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """Rotation angle in [0, pi] between orientations a and b ([..., 4] -> [...]); q and -q are equal."""
    a = quat_normalize_torch(a)
    b = quat_normalize_torch(b)
    d = quat_mul_torch(quat_conjugate_torch(a), b)
    # 2 * atan2(|v|, |w|) is accurate near 0 and pi, unlike 2 * acos(|w|).
    return 2.0 * torch.atan2(d[..., 1:].norm(dim=-1), d[..., 0].abs())


def quat_from_axis_angle_torch(axis: torch.Tensor, angle: torch.Tensor) -> torch.Tensor:
    """[..., 3] axis (any length), [...] angle (rad) -> [..., 4] wxyz."""
    axis = axis / axis.norm(dim=-1, keepdim=True).clamp_min(1e-12)
    half = 0.5 * angle.unsqueeze(-1)
    return torch.cat([torch.cos(half), axis * torch.sin(half)], dim=-1)


def quat_to_matrix_torch(q: torch.Tensor) -> torch.Tensor:
    """[..., 4] wxyz (normalised here) -> [..., 3, 3]; same formula as quat_to_matrix_np."""
    w, x, y, z = quat_normalize_torch(q).unbind(-1)
    return torch.stack(
        [
            torch.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
            torch.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
            torch.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1),
        ],
        -2,
    )


def matrix_to_quat_torch(r: torch.Tensor) -> torch.Tensor:
    """[..., 3, 3] -> [..., 4] unit wxyz with w >= 0; matrix_to_quat_np's branches, batched with where()."""
    m00, m01, m02 = r[..., 0, 0], r[..., 0, 1], r[..., 0, 2]
    m10, m11, m12 = r[..., 1, 0], r[..., 1, 1], r[..., 1, 2]
    m20, m21, m22 = r[..., 2, 0], r[..., 2, 1], r[..., 2, 2]
    tr = m00 + m11 + m22

    def s_of(x: torch.Tensor) -> torch.Tensor:  # clamped: the branches not taken must stay finite
        return 2.0 * torch.sqrt(x.clamp_min(1e-12))

    s0, s1 = s_of(tr + 1.0), s_of(1.0 + m00 - m11 - m22)
    s2, s3 = s_of(1.0 + m11 - m00 - m22), s_of(1.0 + m22 - m00 - m11)
    q0 = torch.stack([0.25 * s0, (m21 - m12) / s0, (m02 - m20) / s0, (m10 - m01) / s0], -1)
    q1 = torch.stack([(m21 - m12) / s1, 0.25 * s1, (m01 + m10) / s1, (m02 + m20) / s1], -1)
    q2 = torch.stack([(m02 - m20) / s2, (m01 + m10) / s2, 0.25 * s2, (m12 + m21) / s2], -1)
    q3 = torch.stack([(m10 - m01) / s3, (m02 + m20) / s3, (m12 + m21) / s3, 0.25 * s3], -1)
    c0 = (tr > 0).unsqueeze(-1)
    c1 = ((m00 > m11) & (m00 > m22)).unsqueeze(-1)
    c2 = (m11 > m22).unsqueeze(-1)
    q = torch.where(c0, q0, torch.where(c1, q1, torch.where(c2, q2, q3)))
    q = quat_normalize_torch(q)
    return torch.where(q[..., :1] < 0, -q, q)


# ---- poses [..., 7] = (x, y, z, qw, qx, qy, qz)


def pose_inverse_torch(p: torch.Tensor) -> torch.Tensor:
    q_inv = quat_conjugate_torch(quat_normalize_torch(p[..., 3:]))
    return torch.cat([-quat_apply_torch(q_inv, p[..., :3]), q_inv], dim=-1)


def pose_compose_torch(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """a * b: the pose b (expressed in frame a) in a's parent frame."""
    qa = quat_normalize_torch(a[..., 3:])
    return torch.cat(
        [a[..., :3] + quat_apply_torch(qa, b[..., :3]), quat_mul_torch(qa, quat_normalize_torch(b[..., 3:]))], dim=-1
    )


def pose_relative_torch(frame: torch.Tensor, p: torch.Tensor) -> torch.Tensor:
    """Pose p (world) expressed in `frame` (world): inv(frame) * p."""
    return pose_compose_torch(pose_inverse_torch(frame), p)


def pose_error_torch(a: torch.Tensor, b: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """(position distance, rotation angle) between poses a and b ([..., 7] -> two [...])."""
    return (a[..., :3] - b[..., :3]).norm(dim=-1), quat_angle_torch(a[..., 3:], b[..., 3:])


def pose_estimate_error(key, pos_std: float, yaw_std: float) -> tuple[np.ndarray, float]:
    """(dxy [2] m, dyaw rad): a pose estimator's error on an object's table pose, Gaussian with std `pos_std` (m, per
    horizontal axis) and `yaw_std` (rad), drawn from numpy's rng of `key` (a seed sequence: the episode's seed and the
    caller's stream) alone, so an episode's estimate never depends on what ran before it."""
    err = np.random.default_rng([int(k) for k in key]).standard_normal(3)
    return pos_std * err[:2], float(yaw_std * err[2])

