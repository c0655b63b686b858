"""Batched torch pose helpers. Poses are [..., 7] = (x, y, z, qw, qx, qy, qz); quaternions wxyz.

Everything broadcasts over leading dims and runs on the inputs' device and dtype.
"""

from __future__ import annotations

import math

import torch


def quat_normalize(q: torch.Tensor) -> torch.Tensor:
    return q / q.norm(dim=-1, keepdim=True).clamp_min(1e-12)


def quat_conjugate(q: torch.Tensor) -> torch.Tensor:
    return torch.cat([q[..., :1], -q[..., 1:]], dim=-1)


def quat_mul(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """Hamilton product a * b (wxyz)."""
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


def quat_apply(q: torch.Tensor, v: torch.Tensor) -> torch.Tensor:
    """Rotate vectors v [..., 3] by unit quaternions q [..., 4]."""
    w = q[..., :1]
    u = q[..., 1:]
    t = 2.0 * torch.cross(u, v, dim=-1)
    return v + w * t + torch.cross(u, t, dim=-1)


def quat_angle(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """Rotation angle in [0, pi] between orientations a and b ([..., 4] -> [...]); q and -q are equal."""
    a = quat_normalize(a)
    b = quat_normalize(b)
    d = quat_mul(quat_conjugate(a), b)
    # 2 * atan2(|v|, |w|) is accurate near 0 and pi, unlike 2 * acos(|w|).
    return 2.0 * torch.atan2(d[..., 1:].norm(dim=-1), d[..., 0].abs())


def quat_from_axis_angle(axis: torch.Tensor, angle: torch.Tensor) -> torch.Tensor:
    axis = axis / axis.norm(dim=-1, keepdim=True).clamp_min(1e-12)
    half = 0.5 * angle.unsqueeze(-1)
    return torch.cat([torch.cos(half), axis * torch.sin(half)], dim=-1)


def pose_inverse(p: torch.Tensor) -> torch.Tensor:
    q_inv = quat_conjugate(quat_normalize(p[..., 3:]))
    return torch.cat([-quat_apply(q_inv, p[..., :3]), q_inv], dim=-1)


def pose_compose(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """a * b: the pose b (expressed in frame a) in a's parent frame."""
    qa = quat_normalize(a[..., 3:])
    return torch.cat([a[..., :3] + quat_apply(qa, b[..., :3]), quat_mul(qa, quat_normalize(b[..., 3:]))], dim=-1)


def pose_relative(frame: torch.Tensor, p: torch.Tensor) -> torch.Tensor:
    """Pose p (world) expressed in `frame` (world): inv(frame) * p."""
    return pose_compose(pose_inverse(frame), p)


def pose_error(a: torch.Tensor, b: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """(position distance, rotation angle) between poses a and b ([..., 7] -> two [...])."""
    return (a[..., :3] - b[..., :3]).norm(dim=-1), quat_angle(a[..., 3:], b[..., 3:])


PI = math.pi
