"""Curriculum sigma schedule on scripted success series."""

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
