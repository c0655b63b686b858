"""An episode does not depend on what ran before it in the same env (CPU backend, bit for bit).

Issue 15 item 1: consecutive episodes in one env alternated success and failure while a fresh env
succeeded every time. Writing poses and velocities at reset left two kinds of PhysX state behind (each
body's sleep bookkeeping; the scene's contact-pair order); AdaDexGraspEnv._renew_physx_scene moves the
scene into a new PhysX scene at every reset (docs/envs.md). Here: 3 tasks x 6 consecutive episodes in
one env, each compared step by step (observation, reward, flags, world object pose, finger contacts)
with the same seed in a fresh env. The episodes touch the object (reference approach + closing
fingers + arm jitter, asserted) and some end with the object in the air (teleported up: success, the
state a lifting episode leaves behind), which is what exposed the fault.
"""

from __future__ import annotations

import numpy as np
import pytest
import torch

from adadex.envs import make_env
from adadex.envs.agent import HAND_DELTA
from adadex.robot import ACTUATED_JOINTS, REFERENCE_JOINTS

TASKS = ("sugar_pose2", "mustard_pose1", "bleach_pose2")  # three objects
SEEDS = (0, 1, 2, 0, 3, 1)  # six consecutive episodes in one env (repeats included)
HORIZON = 50
SIGMA = 0.5
_IDX = [REFERENCE_JOINTS.index(j) for j in ACTUATED_JOINTS]


def _reference(task: str):
    """(reference, shipped?) whatever load_reference gives now (tests must not depend on its content)."""
    try:
        from adadex.retarget import load_reference

        return load_reference(task), True
    except Exception:  # noqa: BLE001  (no shipped reference: synthetic FK one)
        from envs_common import fk_reference

        return fk_reference(task, task.split("_")[0]), False


def _script(ref, seed: int, lo: np.ndarray, hi: np.ndarray) -> tuple[list[np.ndarray], int | None]:
    """Seeded actions: the reference spread over the episode with arm jitter, fingers closing at full rate
    from the pre-grasp frame on. Odd seeds also lift the object 0.25 m at step HORIZON - 12 (a teleport:
    the next step reports success and ends the episode with the object in the air)."""
    rng = np.random.default_rng(1000 + seed)
    q = np.asarray(ref.qpos)[:, _IDX]
    n = q.shape[0]
    frames = np.clip(np.round(np.arange(HORIZON) / (HORIZON - 12) * (n - 1)), 0, n - 1).astype(int)
    close_at = int(np.argmax(frames >= min(ref.pregrasp_index, n - 1)))
    target, acts = q[0].copy(), []
    for t in range(HORIZON):
        a = np.clip(q[frames[t]] - target, lo, hi)
        a[:7] += rng.uniform(-0.3, 0.3, 7) * hi[:7]
        if t >= close_at:
            a[7:] = HAND_DELTA
        a = np.clip(a, lo, hi).astype(np.float32)
        target = target + a
        acts.append(a)
    return acts, (HORIZON - 12 if seed % 2 else None)


def _episode(env, ref, seed: int) -> dict[str, np.ndarray]:
    u = env.unwrapped
    u.set_pose_noise(SIGMA)
    obs, _ = env.reset(seed=seed)
    acts, lift_at = _script(ref, seed, env.action_space.low, env.action_space.high)
    rec = {"obs": [obs.numpy().copy()], "reward": [], "flags": [], "obj_pose": [], "contacts": []}
    for t, a in enumerate(acts):
        if t == lift_at:
            p = u.obj_init_pose.clone()
            p[:, 2] += 0.25
            init = u.obj_init_pose.clone()
            u.set_object_pose(p)
            u.obj_init_pose[:] = init  # the lift is measured from the episode's start pose
        obs, rew, term, trunc, info = env.step(torch.from_numpy(a)[None])
        rec["obs"].append(obs.numpy().copy())
        rec["reward"].append(rew.numpy().copy())
        rec["flags"].append(np.array([bool(term[0]), bool(trunc[0]), bool(info["success"][0])]))
        rec["obj_pose"].append(u.obj.pose.raw_pose.numpy().copy())
        rec["contacts"].append(info["contacts"].numpy().copy())
        if term[0] or trunc[0]:
            break
    return {k: np.stack(v) for k, v in rec.items()}


def _diff(a: dict, b: dict) -> str | None:
    """None when bit-identical, else where the first difference is."""
    for k in a:
        if a[k].shape != b[k].shape:
            return f"{k}: shapes {a[k].shape} vs {b[k].shape} (episode lengths differ)"
        bad = np.nonzero((a[k] != b[k]).reshape(a[k].shape[0], -1).any(-1))[0]
        if len(bad):
            return f"{k} first differs at step {int(bad[0])} (max |diff| {np.abs(a[k].astype(float) - b[k].astype(float)).max():.3g})"
    return None


@pytest.fixture(scope="module")
def fresh():
    """Per task: the reference and, per seed, the episode in a newly made env."""
    out = {}
    for task in TASKS:
        ref, shipped = _reference(task)
        eps = {}
        for seed in sorted(set(SEEDS)):
            env = make_env(task, reference=ref, horizon=HORIZON)
            eps[seed] = _episode(env, ref, seed)
            env.close()
        out[task] = (ref, shipped, eps)
    return out


@pytest.mark.parametrize("task", TASKS)
def test_consecutive_episodes_equal_fresh_env(fresh, task):
    ref, shipped, eps = fresh[task]
    env = make_env(task, reference=ref, horizon=HORIZON)
    try:
        for k, seed in enumerate(SEEDS):
            got = _episode(env, ref, seed)
            where = _diff(got, eps[seed])
            assert where is None, f"{task}: episode {k + 1} (seed {seed}) differs from a fresh env's: {where}"
    finally:
        env.close()
    contact_steps = sum(int(e["contacts"].any(-1).sum()) for e in eps.values())
    if shipped:  # the comparison must have covered finger-object contact
        assert contact_steps > 0, f"{task}: no finger-object contact in any episode; the test would not exercise contacts"
    assert any(e["flags"][-1, 2] for e in eps.values()), "no episode ended in success (object in the air)"


def test_without_renewal_history_leaks(fresh):
    """The reproducer is sensitive: with the scene renewal switched off some episode differs (the fault)."""
    leaks = []
    for task in TASKS:
        ref, _, eps = fresh[task]
        env = make_env(task, reference=ref, horizon=HORIZON)
        env.unwrapped.renew_physx_scene = False
        try:
            for k, seed in enumerate(SEEDS):
                where = _diff(_episode(env, ref, seed), eps[seed])
                if where is not None:
                    leaks.append(f"{task} episode {k + 1}: {where}")
        finally:
            env.close()
    assert leaks, "no episode differed without the renewal: the reproducer no longer shows the fault"


def test_renewal_keeps_handles_and_config():
    """The renewed scene is a new PhysX scene with the same entities (same objects), config and timestep."""
    env = make_env("sugar_pose2", reference=_reference("sugar_pose2")[0], horizon=HORIZON, seed=0)
    u = env.unwrapped
    px0, ents0 = u.scene.px, list(u.scene.sub_scenes[0].entities)
    cfg0 = px0.config
    env.step(np.zeros(13, np.float32))
    env.reset(seed=1)
    px1 = u.scene.px
    assert px1 is not px0 and px1 is u.scene.sub_scenes[0].physx_system
    assert list(u.scene.sub_scenes[0].entities) == ents0
    assert px1.timestep == px0.timestep
    for k in ("enable_pcm", "enable_tgs", "enable_ccd", "enable_enhanced_determinism", "bounce_threshold"):
        assert getattr(px1.config, k) == getattr(cfg0, k), k
    assert u.agent.robot._objs[0].root.entity.scene is u.scene.sub_scenes[0]
    env.close()
