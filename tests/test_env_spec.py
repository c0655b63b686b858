"""EnvSpec: the one description of a run's env, built once from the config (adadex.run_config.env_spec)."""

from __future__ import annotations

import pickle

import pytest
from hydra import compose

from adadex.envs import EnvSpec
from adadex.envs.spec import CONTROL_FREQ, HORIZON, POS_NOISE_MAX, YAW_NOISE_MAX_DEG
from adadex.run_config import env_spec, reward_config


def test_spec_of_a_run_config(hydra_ctx):
    cfg = compose("config", overrides=["+exp=ours", "env=mustard_pose1", "curriculum.p_max=0.03",
                                       "curriculum.theta_max_deg=20", "+env.kwargs.action_mode=residual"])
    s = env_spec(cfg)
    assert (s.task, s.horizon, s.control_freq, s.num_envs, s.backend) == ("mustard_pose1", HORIZON, CONTROL_FREQ, 1, "cpu")
    assert (s.pos_noise_max, s.yaw_noise_max_deg) == (0.03, 20.0) and s.reward == reward_config(cfg)
    assert s.kwargs == {"action_mode": "residual", "nan_policy": "terminate", "observe_reward_state": True}
    assert s.reference is None and s.stop_at_success is False
    sparse = env_spec(compose("config", overrides=["+exp=ours", "sparse_reward=true", "env.reference=v2"]))
    assert sparse.reward is None and str(sparse.reference).endswith("references/sugar_pose2.npz")
    pick = env_spec(compose("config", overrides=["env=pickcube"]))
    assert pick.maniskill_id == "PickCube-v1" and pick.horizon == 50 and pick.kwargs == {}
    assert pickle.loads(pickle.dumps(s)) == s  # an async collector's worker builds its env from it


def test_defaults_are_the_spec_constants(hydra_ctx):
    from adadex.curriculum import CurriculumConfig
    from adadex.skills import protocol

    cfg = compose("config", overrides=[])
    assert (cfg.env.horizon, cfg.env.control_freq) == (HORIZON, CONTROL_FREQ) == (protocol.HORIZON, int(protocol.CONTROL_FREQ))
    assert (CurriculumConfig().p_max, CurriculumConfig().theta_max_deg) == (POS_NOISE_MAX, YAW_NOISE_MAX_DEG)
    s = EnvSpec("sugar_pose2")
    assert (s.pos_noise_max, s.yaw_noise_max_deg, s.reward, s.sim_backend) == (POS_NOISE_MAX, YAW_NOISE_MAX_DEG, None, "physx_cpu")


def test_replace_merges_kwargs_and_bad_specs_are_refused():
    s = EnvSpec("sugar_pose2", kwargs={"nan_policy": "terminate"})
    t = s.replace(num_envs=1, kwargs={"object_centric": True})
    assert t.kwargs == {"nan_policy": "terminate", "object_centric": True} and s.kwargs == {"nan_policy": "terminate"}
    with pytest.raises(ValueError, match="backend"):
        EnvSpec("sugar_pose2", backend="tpu")
    with pytest.raises(ValueError, match="horizon"):
        EnvSpec("sugar_pose2", horizon=0)


def test_a_spec_makes_its_env():
    env = EnvSpec("sugar_pose2", horizon=7, pos_noise_max=0.02, kwargs={"object_centric": True}).make(seed=0)
    try:
        u = env.unwrapped
        assert (u.horizon, u.pos_noise_max, u.object_centric, u.reward) == (7, 0.02, True, None)
    finally:
        env.close()


def test_no_cuda_render_warning_on_a_cpu_machine():
    """Issue 34: without CUDA, neither a built-in ManiSkill env nor an AdaDex task asks for the CUDA
    renderer (ManiSkill's 'Requested to use render device "sapien_cuda"' warning on every run)."""
    import subprocess
    import sys

    import torch

    if torch.cuda.is_available():
        pytest.skip("a CUDA machine renders with sapien_cuda by design")
    code = ("from adadex.envs.spec import EnvSpec\n"
            "for s in (EnvSpec('pushcube', horizon=5, maniskill_id='PushCube-v1'), EnvSpec('sugar_pose2', horizon=5)):\n"
            "    e = s.make(); e.reset(seed=0); e.close()\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr[-2000:]
    assert "sapien_cuda" not in out.stderr + out.stdout, out.stderr[-2000:]
