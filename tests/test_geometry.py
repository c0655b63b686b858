"""adadex.geometry: numpy and torch agree, round trips, known rotations, sign conventions (wxyz)."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch
from scipy.spatial.transform import Rotation

from adadex import geometry as G


def _quats(n: int = 200, seed: int = 0) -> np.ndarray:
    q = np.random.default_rng(seed).normal(size=(n, 4))
    return q / np.linalg.norm(q, axis=1, keepdims=True)


def _near_half_turns(n: int = 60, seed: int = 1) -> np.ndarray:
    """Rotations within ~1e-3 rad of 180 degrees about each axis: the negative-trace branches."""
    rng = np.random.default_rng(seed)
    axes = np.repeat(np.eye(3), n // 3, axis=0)
    return Rotation.from_rotvec(np.pi * axes + 1e-3 * rng.normal(size=(len(axes), 3))).as_matrix()


def _same_rotation(a: np.ndarray, b: np.ndarray, atol: float = 1e-12) -> bool:
    return bool(np.all(np.minimum(np.abs(a - b).max(-1), np.abs(a + b).max(-1)) < atol))


def test_known_rotations():
    c = math.sqrt(0.5)
    q_z90 = np.array([c, 0.0, 0.0, c])
    np.testing.assert_allclose(G.quat_from_axis_angle_np([0, 0, 2.0], math.pi / 2), q_z90, atol=1e-15)
    r = G.quat_to_matrix_np(q_z90)
    np.testing.assert_allclose(r @ [1.0, 0, 0], [0, 1.0, 0], atol=1e-15)  # x -> y: right-handed about +z
    np.testing.assert_allclose(r, G.rot_z_np(math.pi / 2), atol=1e-15)
    np.testing.assert_allclose(G.quat_apply_np(q_z90, [1.0, 0, 0]), [0, 1.0, 0], atol=1e-15)
    np.testing.assert_allclose(G.axis_angle_to_matrix_np((1, 0, 0), math.pi / 2) @ [0, 1.0, 0], [0, 0, 1.0], atol=1e-15)
    np.testing.assert_allclose(G.quat_to_matrix_np([1.0, 0, 0, 0]), np.eye(3))
    np.testing.assert_allclose(G.matrix_to_quat_np(np.eye(3)), [1.0, 0, 0, 0])
    # scipy (xyzw) as an independent check of the wxyz convention
    q = _quats(50)
    np.testing.assert_allclose(G.quat_to_matrix_np(q), Rotation.from_quat(q[:, [1, 2, 3, 0]]).as_matrix(), atol=1e-12)


def test_matrix_quat_round_trips_and_w_nonnegative():
    q = _quats()
    r = np.concatenate([G.quat_to_matrix_np(q), _near_half_turns()])
    for to_quat in (G.matrix_to_quat_np, G.matrix_to_quat_eigen_np):
        qq = to_quat(r)
        assert qq.shape == (len(r), 4) and np.all(qq[:, 0] >= 0)
        np.testing.assert_allclose(np.linalg.norm(qq, axis=1), 1.0, atol=1e-12)
        np.testing.assert_allclose(G.quat_to_matrix_np(qq), r, atol=1e-12)  # matrix -> quat -> matrix
    assert _same_rotation(G.matrix_to_quat_np(r[: len(q)]), q)  # quat -> matrix -> quat, up to sign
    # batch shapes are kept
    assert G.matrix_to_quat_np(r[:6].reshape(2, 3, 3, 3)).shape == (2, 3, 4)
    assert G.quat_to_matrix_np(q[:6].reshape(2, 3, 4)).shape == (2, 3, 3, 3)


def test_eigen_variant_is_pinocchio_bit_for_bit():
    pin = pytest.importorskip("pinocchio")
    r = np.concatenate([G.quat_to_matrix_np(_quats(500)), _near_half_turns(),
                        np.diag([1.0, -1, -1])[None], np.diag([-1.0, 1, -1])[None], np.diag([-1.0, -1, 1])[None]])
    for m in r:
        c = pin.Quaternion(m).coeffs()  # xyzw
        q = np.array([c[3], c[0], c[1], c[2]])
        assert np.array_equal(G.matrix_to_quat_eigen_np(m), q if q[0] >= 0 else -q)


@pytest.mark.parametrize("dtype", [torch.float64, torch.float32])
def test_numpy_and_torch_agree(dtype):
    tol = 1e-12 if dtype == torch.float64 else 2e-6
    q, p = _quats(100, 0), _quats(100, 1)
    v = np.random.default_rng(2).normal(size=(100, 3))
    t = lambda a: torch.as_tensor(a, dtype=dtype)  # noqa: E731
    n = lambda a: a.double().numpy()  # noqa: E731
    np.testing.assert_allclose(n(G.quat_to_matrix_torch(t(q))), G.quat_to_matrix_np(q), atol=tol)
    np.testing.assert_allclose(n(G.quat_mul_torch(t(q), t(p))), G.quat_mul_np(q, p), atol=tol)
    np.testing.assert_allclose(n(G.quat_conjugate_torch(t(q))), G.quat_conjugate_np(q), atol=0)
    np.testing.assert_allclose(n(G.quat_apply_torch(t(q), t(v))), G.quat_apply_np(q, v), atol=10 * tol)
    np.testing.assert_allclose(n(G.quat_angle_torch(t(q), t(p))), G.quat_angle_np(q, p), atol=10 * tol)
    np.testing.assert_allclose(n(G.quat_normalize_torch(t(3 * q))), G.quat_normalize_np(3 * q), atol=tol)
    ang = np.linspace(-3, 3, 100)
    np.testing.assert_allclose(n(G.quat_from_axis_angle_torch(t(v), t(ang))), G.quat_from_axis_angle_np(v, ang), atol=tol)
    r = np.concatenate([G.quat_to_matrix_np(q), _near_half_turns()])
    qt = n(G.matrix_to_quat_torch(t(r)))
    assert np.all(qt[:, 0] >= 0)
    assert _same_rotation(qt, G.matrix_to_quat_np(r), atol=1e-10 if dtype == torch.float64 else 1e-5)


def test_product_and_apply_match_matrices():
    q, p = _quats(50, 3), _quats(50, 4)
    v = np.random.default_rng(5).normal(size=(50, 3))
    rq, rp = G.quat_to_matrix_np(q), G.quat_to_matrix_np(p)
    np.testing.assert_allclose(G.quat_to_matrix_np(G.quat_mul_np(q, p)), rq @ rp, atol=1e-12)  # a * b: b first
    np.testing.assert_allclose(G.quat_apply_np(q, v), np.einsum("nij,nj->ni", rq, v), atol=1e-12)
    np.testing.assert_allclose(G.quat_mul_np(q, G.quat_conjugate_np(q)), np.tile([1.0, 0, 0, 0], (50, 1)), atol=1e-12)


def test_angle_symmetric_double_cover_and_exact():
    q, p = _quats(80, 6), _quats(80, 7)
    np.testing.assert_allclose(G.quat_angle_np(q, p), G.quat_angle_np(p, q), atol=1e-12)
    np.testing.assert_allclose(G.quat_angle_np(q, -q), 0.0, atol=1e-7)
    np.testing.assert_allclose(G.quat_angle_np(q, -p), G.quat_angle_np(q, p), atol=1e-12)
    a = np.linspace(0.0, math.pi, 9)
    qa = G.quat_from_axis_angle_np(np.tile([0.3, -0.5, 0.8], (9, 1)), a)
    np.testing.assert_allclose(G.quat_angle_np(np.tile([1.0, 0, 0, 0], (9, 1)), qa), a, atol=1e-12)
    tq, tp = torch.tensor(q), torch.tensor(p)
    assert torch.allclose(G.quat_angle_torch(tq, tp), G.quat_angle_torch(tp, tq), atol=1e-12)
    assert float(G.quat_angle_torch(tq, -tq).abs().max()) < 1e-7
    assert float(G.quat_angle_np(q, p).max()) <= math.pi


def test_rotvec_slerp_and_continuity():
    rng = np.random.default_rng(8)
    for v in rng.normal(size=(30, 3)):
        v = v / np.linalg.norm(v) * rng.uniform(0.01, 3.1)
        r = G.rotvec_to_matrix_np(v)
        np.testing.assert_allclose(r, Rotation.from_rotvec(v).as_matrix(), atol=1e-12)
        np.testing.assert_allclose(G.matrix_to_rotvec_np(r), v, atol=1e-9)
        n = np.linalg.norm(v)
        np.testing.assert_allclose(G.rodrigues_np(v / n, n), r, atol=1e-12)
    np.testing.assert_array_equal(G.rotvec_to_matrix_np(np.zeros(3)), np.eye(3))
    np.testing.assert_array_equal(G.matrix_to_rotvec_np(np.eye(3)), np.zeros(3))
    np.testing.assert_allclose(G.skew_np(np.array([1.0, 2, 3])) @ [4.0, 5, 6], np.cross([1.0, 2, 3], [4.0, 5, 6]))
    r0, r1 = G.rot_z_np(0.2), G.rot_z_np(1.0) @ G.axis_angle_to_matrix_np((1, 0, 0), 0.5)
    np.testing.assert_allclose(G.slerp_matrix_np(r0, r1, 0.0), r0, atol=1e-12)
    np.testing.assert_allclose(G.slerp_matrix_np(r0, r1, 1.0), r1, atol=1e-12)
    q0, qm, q1 = G.matrix_to_quat_np(np.stack([r0, G.slerp_matrix_np(r0, r1, 0.5), r1]))
    np.testing.assert_allclose(G.quat_angle_np(q0, qm), 0.5 * G.quat_angle_np(q0, q1), atol=1e-12)
    # continuity: each quaternion in the hemisphere of the previous one, rotations unchanged
    q = G.quat_from_axis_angle_np(np.tile([0.0, 0, 1], (40, 1)), np.linspace(0, 4 * math.pi, 40))
    q[1::2] *= -1
    c = G.quat_continuous_np(q)
    assert np.all(np.sum(c[1:] * c[:-1], axis=1) > 0)
    assert _same_rotation(c, q)


def test_poses_torch():
    g = torch.Generator().manual_seed(0)
    a = torch.cat([torch.randn(10, 3, generator=g, dtype=torch.float64), torch.tensor(_quats(10, 9))], -1)
    b = torch.cat([torch.randn(10, 3, generator=g, dtype=torch.float64), torch.tensor(_quats(10, 10))], -1)
    rel = G.pose_relative_torch(a, b)
    back = G.pose_compose_torch(a, rel)
    pos, ang = G.pose_error_torch(back, b)
    assert float(pos.max()) < 1e-12 and float(ang.max()) < 1e-7
    ident = G.pose_compose_torch(G.pose_inverse_torch(a), a)
    assert torch.allclose(ident[:, :3], torch.zeros(10, 3, dtype=torch.float64), atol=1e-12)
    assert torch.allclose(ident[:, 3:].abs(), torch.tensor([1.0, 0, 0, 0], dtype=torch.float64).expand(10, 4), atol=1e-12)
