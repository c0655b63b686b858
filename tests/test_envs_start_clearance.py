"""Perturbed initial poses never start the object inside the robot (AdaDexGraspEnv.start_penetration_max).

Without the check, 5 of 30 sigma = 1 test poses of mustard_pose1 put the bottle into the hand's fingers at reset
and PhysX threw it away in the first step, whatever the policy did (docs/envs.md). Here: a pose the check draws
again ends clear of the robot; a pose it keeps gives the episode of an unchecked env bit for bit; sigma 0 is
never checked."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from adadex.envs import make_env

TASK = "mustard_pose1"
SEEDS = range(40)


def _env(spm):
    env = make_env(TASK, num_envs=1, sim_backend="physx_cpu", reward_cfg=None, start_penetration_max=spm)
    env.unwrapped.set_pose_noise(1.0)
    return env


def _rollout(env, seed: int, steps: int = 6) -> tuple[torch.Tensor, list[np.ndarray]]:
    env.reset(seed=seed)
    u = env.unwrapped
    start = u.obj_init_pose[0].clone()
    poses = []
    for _ in range(steps):
        env.step(np.zeros(env.action_space.shape, dtype=np.float32))
        poses.append(u.obj.pose.raw_pose[0].numpy().copy())
    return start, poses


def test_overlapping_starts_are_drawn_again_and_kept_ones_are_unchanged():
    checked, unchecked = _env(1e-3), _env(None)
    try:
        u = checked.unwrapped
        redrawn, kept = [], []
        for s in SEEDS:
            checked.reset(seed=s)
            (redrawn if u.start_redraws else kept).append(s)
            if redrawn and len(kept) >= 2:
                break
        assert redrawn, f"no start of {TASK} overlapped the robot in {len(SEEDS)} sigma-1 draws"
        assert u.start_redraws_total >= len(redrawn)
        # a redrawn start is clear: the object stays where it was put (it is not thrown out of the hand)
        start, poses = _rollout(checked, redrawn[0])
        assert np.linalg.norm(poses[0][:3] - start[:3].numpy()) < 0.001
        # the unchecked env starts the same seed inside the robot: the first step pushes the object away
        ustart, uposes = _rollout(unchecked, redrawn[0])
        assert np.linalg.norm(uposes[0][:3] - ustart[:3].numpy()) > 0.003
        for s in kept[:2]:  # a kept start: the same episode as without the check, bit for bit
            a, b = _rollout(checked, s), _rollout(unchecked, s)
            assert torch.equal(a[0], b[0]) and all(np.array_equal(x, y) for x, y in zip(a[1], b[1]))
    finally:
        checked.close()
        unchecked.close()


def test_sigma_zero_is_not_checked_and_bad_values_are_refused():
    env = _env(1e-3)
    try:
        env.unwrapped.set_pose_noise(0.0)
        env.reset(seed=0)
        assert not env.unwrapped._checks_start(torch.zeros(1))
        assert env.unwrapped.start_redraws == 0
    finally:
        env.close()
    with pytest.raises(ValueError, match="start_penetration_max"):
        make_env(TASK, num_envs=1, sim_backend="physx_cpu", reward_cfg=None, start_penetration_max=-1.0)


def test_the_test_protocol_reports_its_start_redraws():
    """adadex.rl.evaluate counts the test poses drawn again (test_start_redraws, from the adapter's per-episode
    ep_start_redraws). The env's own total is larger: it also counts the auto-resets after each round's last
    episode, whose episodes are not part of the test. With the check off, none."""
    from adadex.envs.spec import EnvSpec
    from adadex.rl.evaluate import evaluate
    from adadex.rl.torchrl_env import make_torchrl_env

    counts = []
    for spm in (1e-3, None):
        env = make_torchrl_env(EnvSpec(TASK, horizon=3, kwargs={"start_penetration_max": spm}), seed=0)
        try:
            u = env._env.unwrapped
            before = u.start_redraws_total
            shape = env.action_spec.shape
            res = evaluate(env, lambda td, shape=shape: td.set("action", torch.zeros(shape)), episodes=12, sigma=1.0, seed=0)
            counts.append((res["test_start_redraws"], u.start_redraws_total - before))
        finally:
            env.close()
    (checked, total), (unchecked, _) = counts
    assert 0 < checked <= total, "no test pose of these 12 overlapped the robot: pick another seed"
    assert unchecked == 0


def test_unseeded_resets_do_not_depend_on_torch_global_rng():
    """After a seeded reset, the next (unseeded) resets draw the same initial poses whatever else drew from torch's
    global RNG in between (ManiSkill's enhanced_determinism; before, a test's poses after its first episode
    depended on what had run before it in the process)."""
    env = _env(1e-3)
    try:
        runs = []
        for noise in (1, 2):
            env.reset(seed=5)
            torch.manual_seed(noise)
            torch.rand(noise * 7)
            poses = []
            for _ in range(3):
                env.reset()
                poses.append(env.unwrapped.obj_init_pose[0].clone())
            runs.append(torch.stack(poses))
        assert torch.equal(runs[0], runs[1]) and not torch.equal(runs[0][0], runs[0][1])
    finally:
        env.close()
