"""The lean env path (fast=True, default) simulates exactly what the plain ManiSkill path does.

fast=False = ManiSkill's CombinedController / PDJointPosController drive-target loop, BaseEnv.step,
and the Link / Actor / Articulation struct wrappers for every read. Both envs start from the same
reset and get the same actions (a reference replay into a finger squeeze, so contacts happen).
"""

from __future__ import annotations

import numpy as np
import pytest
import torch

from adadex.envs import make_env, reference_schedule
from adadex.envs.agent import HAND_DELTA
from adadex.envs.state_fetch import pose_in_frame, relative_state, relative_state_np1
from adadex.robot import ACTUATED_JOINTS, REFERENCE_JOINTS

STEPS = 55
TASK = "sugar_pose2"


def _reference():
    """The version-2 (kinematic) reference: its squeeze touches the box, so the contact path is tested (the
    refined one's grasp is turned 90 deg, away from this test's scripted closure)."""
    from adadex.retarget.build import load_kinematic_reference

    return load_kinematic_reference(TASK)


def _actions(ref, env) -> list:
    """Reference replay to the pre-grasp frame, then close the fingers (contacts) with arm jitter."""
    idx = [REFERENCE_JOINTS.index(j) for j in ACTUATED_JOINTS]
    sched = reference_schedule(ref, horizon=80)
    lo, hi = env.action_space.low.reshape(-1), env.action_space.high.reshape(-1)
    rng = np.random.default_rng(0)
    target = torch.tensor(ref.qpos[0, idx], dtype=torch.float32)
    acts = []
    for t in range(STEPS):
        if t < 40:
            nxt = torch.tensor(ref.qpos[min(sched[t], ref.pregrasp_index), idx], dtype=torch.float32)
            a = np.clip((nxt - target).numpy(), lo, hi)
        else:
            a = np.concatenate([rng.uniform(-0.2, 0.2, 7) * hi[:7], np.full(6, HAND_DELTA)])
        target = target + torch.as_tensor(a, dtype=torch.float32)
        # alternate the accepted action forms: batched float32 tensor, unbatched float64 numpy
        acts.append(torch.as_tensor(a, dtype=torch.float32)[None] if t % 2 == 0 else a.astype(np.float64))
    return acts


def _close(a, b, atol: float) -> bool:
    a, b = torch.as_tensor(a), torch.as_tensor(b)
    if a.dtype == torch.bool:
        return bool(torch.equal(a, b))
    return a.shape == b.shape and bool(torch.allclose(a.float(), b.float(), atol=atol, rtol=0))


@pytest.fixture(scope="module")
def envs():
    ref = _reference()
    out = {f: make_env(TASK, reference=ref, horizon=80, seed=0, fast=f) for f in (True, False)}
    yield out, ref
    for e in out.values():
        e.close()


def test_fast_and_plain_paths_simulate_the_same(envs):
    (env_by_fast, ref) = envs
    fast, plain = env_by_fast[True], env_by_fast[False]
    assert fast.unwrapped.fast and not plain.unwrapped.fast
    acts = _actions(ref, fast)
    o_f, i_f = fast.reset(seed=0)
    o_p, i_p = plain.reset(seed=0)
    assert _close(o_f, o_p, 1e-6)
    touched = 0
    for t, a in enumerate(acts):
        o_f, r_f, te_f, tr_f, i_f = fast.step(a)
        o_p, r_p, te_p, tr_p, i_p = plain.step(a)
        uf, up = fast.unwrapped, plain.unwrapped
        # the simulated state: bit-identical (same drive targets, same PhysX calls)
        assert torch.equal(uf.agent.robot.get_qpos(), up.agent.robot.get_qpos()), f"qpos differs at step {t}"
        assert torch.equal(uf.agent.robot.get_qvel(), up.agent.robot.get_qvel()), f"qvel differs at step {t}"
        assert torch.equal(uf.obj.pose.raw_pose, up.obj.pose.raw_pose), f"object pose differs at step {t}"
        assert torch.equal(uf.agent.actuated_targets(), up.agent.actuated_targets()), f"targets differ at step {t}"
        # what the agent sees: same up to float32 rounding of the frame changes
        assert o_f.shape == o_p.shape == (1, 124) and _close(o_f, o_p, 1e-5), f"obs differs at step {t}"
        assert _close(r_f, r_p, 1e-6) and torch.equal(te_f, te_p) and torch.equal(tr_f, tr_p)
        assert set(i_f) == set(i_p)
        for k in i_p:
            assert _close(i_f[k], i_p[k], 1e-5), f"info[{k!r}] differs at step {t}"
        touched += int(i_p["contacts"].sum())
    assert touched > 0, "the squeeze never touched the object: the contact path went untested"


def test_state_dict_obs_matches_flat(envs):
    fast = envs[0][True]
    fast.reset(seed=1)
    u = fast.unwrapped
    obs, *_ = fast.step(np.zeros(13, np.float32))
    d = u._get_obs_state_dict(u.get_info())
    flat = torch.cat([*d["agent"].values(), *d["extra"].values()], -1)
    assert torch.equal(flat, obs)
    assert [k for k in d["extra"]] == ["hand_pose", "tip_poses", "obj_pose", "obj_vel", "tip_to_obj", "contacts", "obj_lift", "progress"]


def test_obs_sees_targets_set_outside_step(envs):
    """The flat observation carries the drive targets read in the fetch; targets set after it
    (set_actuated_targets, reset) must still be the ones observed, as on the plain path."""
    fast = envs[0][True]
    fast.reset(seed=2)
    u = fast.unwrapped
    fast.step(np.zeros(13, np.float32))
    new = u.agent.actuated_targets() + 0.01
    u.set_actuated_targets(new)
    obs = u._flat_state_obs()
    assert torch.equal(obs[:, 34:47], u.agent.actuated_targets())
    obs2, *_ = fast.step(np.zeros(13, np.float32))
    assert torch.equal(obs2[:, 34:47], u.agent.actuated_targets())
    info = u.get_info()
    assert info["obj_init_pose"].data_ptr() != u.obj_init_pose.data_ptr()  # a copy, as on the plain path
    assert info["elapsed_steps"].data_ptr() != u._elapsed_steps.data_ptr()


def test_nan_action_rejected_on_cpu_like_maniskill(envs):
    for e in envs[0].values():
        e.reset(seed=0)
        a = np.zeros(13, np.float32)
        a[3] = np.nan
        with pytest.raises(ValueError, match="NaN"):
            e.step(a)


def test_pose_math_matches_maniskill_pose():
    from mani_skill.utils.structs.pose import Pose

    g = torch.Generator().manual_seed(0)

    def rand_pose(*shape):
        p = torch.randn(*shape, 7, generator=g)
        p[..., 3:] /= p[..., 3:].norm(dim=-1, keepdim=True)
        return p

    frame, poses = rand_pose(4), rand_pose(4, 5)
    out = pose_in_frame(frame, poses)
    for k in range(5):
        ref = (Pose.create(frame).inv() * Pose.create(poses[:, k])).raw_pose
        assert torch.allclose(out[:, k, :3], ref[:, :3], atol=1e-5)
        # ManiSkill's product standardises the sign (w >= 0); ours is the raw Hamilton product
        same = torch.minimum((out[:, k, 3:] - ref[:, 3:]).abs().amax(-1), (out[:, k, 3:] + ref[:, 3:]).abs().amax(-1))
        assert float(same.max()) < 1e-5
    bodies, vel = rand_pose(3, 8), torch.randn(3, 6, generator=g)
    t_out = relative_state(bodies, vel)
    n_out = relative_state(bodies.numpy(), vel.numpy())
    for a, b in zip(t_out, n_out):
        assert torch.allclose(a, torch.from_numpy(np.ascontiguousarray(b)), atol=1e-5)
    for a, b in zip(n_out, relative_state_np1(bodies.numpy()[0], vel.numpy()[0])):
        assert np.allclose(a[0], b, atol=1e-6)
    assert torch.allclose(t_out[0], pose_in_frame(bodies[:, 6], bodies[:, :6]), atol=1e-6)
    assert torch.allclose(t_out[1], pose_in_frame(bodies[:, 7], bodies[:, :7]), atol=1e-6)
