"""adadex.deploy.estimated_pose: the deployment test of a closed-loop policy under an estimated object pose, on the
real env of a composed run config (budget=smoke: 16-step episodes) with a scripted policy; the CLI on a trained
checkpoint is in tests/test_rl_inference.py (its smoke run)."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from adadex.deploy import estimated_pose as dep


class ScriptedPolicy:
    """A deterministic closed-loop stand-in for a LoadedPolicy: its action depends on the observation, so a rollout
    planned from another pose commands other targets."""

    def __init__(self, obs_dim: int, act_dim: int) -> None:
        self.w = 5.0 * torch.randn(obs_dim, act_dim, generator=torch.Generator().manual_seed(0))

    def act(self, obs: torch.Tensor) -> torch.Tensor:
        return 0.02 * torch.sin(obs @ self.w)


@pytest.fixture(scope="module")
def env(hydra_ctx):
    from hydra import compose

    from adadex.rl.torchrl_env import env_factory

    cfg = compose("config", overrides=["+exp=ours", "env=sugar_pose2", "budget=smoke"])
    e = env_factory(cfg, 0)()
    e.stop_at_success = False
    yield e
    e.close()


def _final_state(env) -> tuple[np.ndarray, np.ndarray]:
    info = env._env.unwrapped.evaluate()
    q = env._env.unwrapped.agent.robot.get_qpos()
    return np.asarray(info["obj_pose"]).reshape(-1), np.asarray(q).reshape(-1)


def test_reset_option_places_the_object_and_refuses_a_bad_pose(env):
    u = env._env.unwrapped
    env.set_pose_noise(1.0)
    env.set_seed(3)
    env.reset_tensors()
    p = u.obj_init_pose[0].clone()
    q = dep.moved_pose(p, np.array([0.01, -0.02]), math.radians(10))
    env.reset_tensors(obj_pose=q)
    assert torch.allclose(u.obj_init_pose[0], q, atol=1e-6)
    assert torch.allclose(torch.as_tensor(np.asarray(u.evaluate()["obj_pose"])).reshape(-1), q, atol=1e-5)
    with pytest.raises(ValueError, match="obj_pose must be"):
        env.reset_tensors(obj_pose=torch.zeros(3))
    with pytest.raises(ValueError, match="non-zero quaternion"):
        env.reset_tensors(obj_pose=torch.zeros(7))


def test_moved_pose_turns_about_world_z_and_keeps_height_and_tilt():
    q_tilt = torch.tensor([math.cos(0.3), math.sin(0.3), 0.0, 0.0])  # 0.6 rad about x: a lying object
    p = torch.cat([torch.tensor([0.1, 0.2, 0.05]), q_tilt])
    m = dep.moved_pose(p, np.array([0.003, -0.004]), math.radians(90))
    assert torch.allclose(m[:3], torch.tensor([0.103, 0.196, 0.05]))
    assert torch.isclose(m[3:].norm(), torch.tensor(1.0))
    from adadex.geometry import quat_to_matrix_np

    r0, r1 = quat_to_matrix_np(p[3:].numpy()), quat_to_matrix_np(m[3:].numpy())
    rz = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    assert np.allclose(r1, rz @ r0, atol=1e-6)  # the turn is about world z
    assert np.isclose(r1[2, 2], r0[2, 2])  # the tilt stays


def test_estimate_error_is_a_function_of_seed_and_index_with_the_stated_spread():
    a, b = dep.estimate_error(5, 2, (5.0, 3.0)), dep.estimate_error(5, 2, (5.0, 3.0))
    assert np.array_equal(a[0], b[0]) and a[1] == b[1]
    assert not np.array_equal(dep.estimate_error(5, 3, (5.0, 3.0))[0], a[0])
    errs = [dep.estimate_error(0, i, (5.0, 3.0)) for i in range(4000)]
    xy = np.array([e[0] for e in errs])
    yaw = np.array([e[1] for e in errs])
    assert abs(xy.std() - 0.005) < 0.0003 and abs(np.degrees(yaw).std() - 3.0) < 0.15
    zero = dep.estimate_error(0, 1, (0.0, 0.0))
    assert not zero[0].any() and zero[1] == 0.0


def test_test_poses_are_the_plain_test_resets_poses(env):
    from adadex.rl.baselines import ConstantActionPolicy
    from adadex.rl.evaluate import evaluate

    poses = dep.draw_test_poses(env, 3, 1.0, 11)
    seen = []
    u = env._env.unwrapped

    def recording(td):
        if int(u._elapsed_steps.reshape(-1)[0]) == 0:
            seen.append(u.obj_init_pose[0].clone())
        return ConstantActionPolicy(env.action_spec)(td)

    evaluate(env, recording, 3, 1.0, seed=11)
    assert len(seen) == 3 and all(torch.equal(a, b) for a, b in zip(poses, seen))
    assert len({tuple(p.tolist()) for p in poses}) == 3


def test_replaying_a_rollouts_targets_from_its_pose_reproduces_it(env):
    policy = ScriptedPolicy(env.observation_spec["observation"].shape[-1], env.action_spec.shape[-1])
    env.set_pose_noise(1.0)
    env.set_seed(5)
    env.reset_tensors()
    p = env._env.unwrapped.obj_init_pose[0].clone()
    targets, _, steps = dep.policy_rollout(env, policy, p)
    obj_a, q_a = _final_state(env)
    assert targets.shape == (env.horizon, 13) and steps == env.horizon
    moved = (targets[-1] - targets[0]).abs().max()
    assert moved > 1e-3  # the scripted policy moves the robot
    _, n = dep.replay_targets(env, p, targets)
    obj_b, q_b = _final_state(env)
    assert n == env.horizon
    assert np.allclose(obj_a, obj_b, atol=1e-5) and np.allclose(q_a, q_b, atol=1e-5)
    # planned from another pose, the closed-loop policy commands other targets
    other, _, _ = dep.policy_rollout(env, policy, dep.moved_pose(p, np.array([0.02, 0.0]), 0.2))
    assert (other - targets).abs().max() > 1e-4


def test_deployment_test_counts_steps_and_reports_the_three_rates(env):
    policy = ScriptedPolicy(env.observation_spec["observation"].shape[-1], env.action_spec.shape[-1])
    res = dep.deployment_test(env, policy, 2, 1.0, 21, hold_steps=3)
    h = env.horizon
    assert res["episodes"] == 2 and len(res["per_episode"]) == 2
    assert res["simulated_steps"] == 2 * (4 * h + 3 * 3)  # 2 rollouts + 2 replays per pose; 3 of them held
    for k in ("closed_loop_held_rate", "deploy_exact_held_rate", "deploy_estimate_held_rate"):
        assert 0.0 <= res[k] <= 1.0
    e = res["per_episode"][0]
    dxy, dyaw = dep.estimate_error(21, 0, dep.DEFAULT_NOISE)
    assert e["error_xy_mm"] == [round(float(v) * 1000, 2) for v in dxy] and e["error_yaw_deg"] == round(math.degrees(dyaw), 2)
