"""Curriculum sigma schedule on scripted success series; its pose-noise range reaches the env."""

import math
from pathlib import Path

import pytest
import torch

from adadex.curriculum import ZETA_GRID, Curriculum, CurriculumConfig

S, F = True, False


def small(**kw) -> CurriculumConfig:
    base = dict(mode="curriculum", zeta=0.5, increment=0.25, window=4, fixed_fraction=0.4, min_episodes_between_updates=4)
    base.update(kw)
    return CurriculumConfig(**base)


SCRIPT = [  # (global_step, successes, sigma after)
    (10, [S, S, S, S], 0.0),  # fixed stage (step < 40)
    (40, [S, S, S, S], 0.25),  # curriculum starts: rate 1 > 0.5 -> +0.25, window cleared
    (41, [S, S], 0.25),  # window not full
    (42, [S, F], 0.5),  # rate 0.75
    (43, [S, S, F, F], 0.5),  # rate 0.5 does not exceed zeta
    (44, [S, S, S, S], 0.75),
    (45, [F, F, F, F], 0.75),
    (46, [S, S, S, S], 1.0),  # reaches 1
    (47, [S, S, S, S], 1.0),  # capped
]


def test_sigma_sequence_and_full_step():
    cur = Curriculum(small(), total_steps=100)
    assert cur.sigma == 0.0
    got = [cur.update(step, succ) for step, succ, _ in SCRIPT]
    assert got == [s for _, _, s in SCRIPT]
    assert cur.full_step == 46
    assert cur.pose_noise_bounds() == pytest.approx((0.05, 30.0))


def test_min_episodes_and_window_kept():
    cur = Curriculum(small(clear_window_on_update=False, min_episodes_between_updates=6), total_steps=100)
    assert cur.update(50, [S, S, S, S]) == 0.0  # only 4 episodes so far (< 6)
    assert cur.update(51, [S, S]) == 0.25  # 6 episodes, window [S]*4 kept afterwards
    assert cur.window == [S, S, S, S]
    assert cur.update(52, [S, S, S, S, S]) == 0.25  # 5 < 6 since the last increment
    assert cur.update(53, [S]) == 0.5


def test_one_increment_per_call_and_no_float_drift():
    cur = Curriculum(CurriculumConfig(zeta=0.5, window=1, min_episodes_between_updates=0, fixed_fraction=0.0), 1000)
    sig = [cur.update(i, [S]) for i in range(120)]
    assert sig[0] == 0.01 and sig[98] == pytest.approx(0.99) and sig[99] == 1.0 and sig[-1] == 1.0
    assert cur.full_step == 99


def test_fixed_and_direct_modes():
    fixed = Curriculum(small(mode="fixed"), 100)
    direct = Curriculum(small(mode="direct"), 100)
    assert direct.sigma == 1.0 and direct.full_step == 0
    for step, succ, _ in SCRIPT:
        assert fixed.update(step, succ) == 0.0
        assert direct.update(step, succ) == 1.0
    assert fixed.full_step is None


def test_state_dict_round_trip_resumes_exactly():
    a = Curriculum(small(), 100)
    for step, succ, _ in SCRIPT[:4]:
        a.update(step, succ)
    b = Curriculum(small(), 100)
    b.load_state_dict(a.state_dict())
    assert b.sigma == a.sigma and b.window == a.window
    for step, succ, _ in SCRIPT[4:]:
        assert a.update(step, succ) == b.update(step, succ)
    assert a.state_dict() == b.state_dict()


def test_accepts_tensors():
    cur = Curriculum(small(fixed_fraction=0.0), 100)
    assert cur.update(0, torch.tensor([1, 1, 1, 0], dtype=torch.bool)) == 0.25


@pytest.mark.parametrize("zeta", [0.0, 1.0, 1.5, -0.1])
def test_zeta_out_of_range(zeta):
    with pytest.raises(ValueError, match="zeta"):
        CurriculumConfig(zeta=zeta)


def test_zeta_grid_valid():
    for z in ZETA_GRID:
        CurriculumConfig(zeta=z)


# ---- curriculum.p_max / theta_max_deg reach the env (issue 15 item 4) ----------------------------
def test_pose_noise_range_validated_and_passed():
    from adadex.curriculum import with_pose_noise_kwargs

    for bad in (dict(p_max=-0.01), dict(p_max=float("inf")), dict(theta_max_deg=-1.0), dict(theta_max_deg=181.0)):
        with pytest.raises(ValueError, match="p_max|theta_max_deg"):
            CurriculumConfig(**bad)
    assert CurriculumConfig().env_kwargs() == {"pos_noise_max": 0.05, "yaw_noise_max_deg": 30.0}  # env defaults
    got = with_pose_noise_kwargs(CurriculumConfig(p_max=0.1, theta_max_deg=45.0), {"nan_policy": "raise"})
    assert got == {"nan_policy": "raise", "pos_noise_max": 0.1, "yaw_noise_max_deg": 45.0}
    assert with_pose_noise_kwargs(CurriculumConfig(), {"pos_noise_max": 0.05}) == CurriculumConfig().env_kwargs()
    with pytest.raises(ValueError, match="curriculum.p_max"):
        with_pose_noise_kwargs(CurriculumConfig(), {"pos_noise_max": 0.07})


def _run_cfg(*overrides: str):
    from hydra import compose, initialize_config_dir
    from hydra.core.global_hydra import GlobalHydra

    from adadex.config import register_configs

    conf = Path(__file__).resolve().parents[1] / "conf"
    register_configs()
    GlobalHydra.instance().clear()
    try:
        with initialize_config_dir(config_dir=str(conf), version_base="1.3"):
            return compose("config", overrides=["env=sugar_pose2", "sim.backend=cpu", "budget.num_envs=1",
                                                 "sim.parallel=false", *overrides])
    finally:
        GlobalHydra.instance().clear()


def test_curriculum_override_changes_sampled_poses():
    """env_factory (the run's env builder) gives the env curriculum.p_max / theta_max_deg: at sigma = 1 and
    the same seed, doubling both doubles the sampled xy offset and yaw; the defaults are the env's own."""
    from adadex.envs.grasp_env import POS_NOISE_MAX, YAW_NOISE_MAX_DEG
    from adadex.envs.state_fetch import _quat_mul
    from adadex.rl.torchrl_env import env_factory

    def sampled(*overrides):
        env = env_factory(_run_cfg(*overrides), seed=0)()
        try:
            gym_env = env._env
            u = gym_env.unwrapped
            u.set_pose_noise(1.0)
            gym_env.reset(seed=7)
            pose, ref = u.obj_init_pose[0].clone(), u._ref_obj_pose0.clone()
            rel = _quat_mul(pose[3:], ref[3:] * torch.tensor([1.0, -1, -1, -1]))  # q = q_yaw (x) q_ref
            yaw = 2 * torch.atan2(rel[3], rel[0])
            return (u.pos_noise_max, u.yaw_noise_max), pose[:2] - ref[:2], yaw
        finally:
            env.close()

    # the sampler alone: without the start check, which draws a pose again where the object would start inside the
    # robot (at twice the range this seed's first draw does)
    off = "+env.kwargs.start_penetration_max=null"
    (p0, y0), dxy0, yaw0 = sampled(off)
    (p1, y1), dxy1, yaw1 = sampled(off, "curriculum.p_max=0.1", "curriculum.theta_max_deg=60")
    assert p0 == POS_NOISE_MAX and y0 == pytest.approx(math.radians(YAW_NOISE_MAX_DEG))
    assert p1 == 0.1 and y1 == pytest.approx(math.radians(60.0))
    assert float(dxy0.abs().max()) > 1e-3 and float(yaw0.abs()) > 1e-3  # the noise is really sampled
    assert torch.allclose(dxy1, 2 * dxy0, atol=1e-6) and float(yaw1) == pytest.approx(2 * float(yaw0), abs=1e-5)
