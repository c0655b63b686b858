"""physx_cuda smoke tests (skipped without CUDA): build, reset, step; shapes, finiteness, and the
fast path (one rigid-body gather, one contact-pair query) against the ManiSkill struct wrappers."""

from __future__ import annotations

import numpy as np
import pytest
import torch

pytestmark = pytest.mark.gpu

if not torch.cuda.is_available():
    pytest.skip("needs CUDA (physx_cuda)", allow_module_level=True)

from adadex.envs import make_env  # noqa: E402

N = 16


@pytest.fixture(scope="module")
def env():
    from adadex.retarget import load_reference

    e = make_env("sugar_pose2", num_envs=N, sim_backend="gpu", reference=load_reference("sugar_pose2"), seed=0)
    yield e
    e.close()


def test_gpu_step_shapes_and_finite(env):
    u = env.unwrapped
    assert u.gpu_sim_enabled and u.device.type == "cuda"
    obs, info = env.reset(seed=0)
    assert obs.shape == (N, 124) and obs.device.type == "cuda"
    hi = torch.as_tensor(u.single_action_space.high, device=u.device)
    for _ in range(20):
        obs, rew, term, trunc, info = env.step((torch.rand(N, 13, device=u.device) * 2 - 1) * hi)
    assert obs.shape == (N, 124) and torch.isfinite(obs).all()
    assert rew.shape == term.shape == trunc.shape == (N,)
    assert info["contacts"].shape == (N, 5) and info["contacts"].dtype == torch.bool
    assert info["tip_rel_obj"].shape == (N, 5, 7) and info["palm_rel_obj"].shape == (N, 7)
    assert torch.isfinite(info["tip_rel_obj"]).all() and not info["fail"].any()


def test_gpu_fast_fetch_matches_struct_wrappers(env):
    u = env.unwrapped
    env.step(torch.zeros(N, 13, device=u.device))
    u._state_cache = None
    fast = u._fetch_state()
    plain = u._fetch_state_plain()
    for k in ("qpos", "qvel", "bodies", "obj_vel", "force"):
        assert torch.allclose(fast[k], plain[k], atol=1e-6), k


def test_gpu_partial_reset_and_pose_noise(env):
    u = env.unwrapped
    u.set_pose_noise(torch.linspace(0, 1, N, device=u.device))
    env.reset(seed=1, options=dict(env_idx=torch.arange(0, N, 2, device=u.device)))
    obs, *_ = env.step(np.zeros((N, 13), np.float32))
    assert torch.isfinite(obs).all()
    u.set_pose_noise(0.0)
