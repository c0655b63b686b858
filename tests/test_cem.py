"""The shared CEM steps (adadex.algos.cem) that the edit search and reference refinement both take."""

from __future__ import annotations

import numpy as np

from adadex.algos import cem

LO, HI = np.array([0.0, -1.0, 10.0]), np.array([1.0, 1.0, 20.0])


def test_sample_stays_in_the_box_and_keeps_the_mean_first():
    rng = np.random.default_rng(0)
    mean, std = np.array([0.9, 0.0, 19.5]), np.array([1.0, 5.0, 3.0])  # a wide Gaussian near the box's edge
    for uniform in (True, False):
        xs = cem.sample(rng, mean, std, LO, HI, 64, uniform=uniform)
        assert xs.shape == (64, 3) and np.all(xs >= LO) and np.all(xs <= HI)
        np.testing.assert_array_equal(xs[0], mean)
    outside = np.array([2.0, -3.0, 15.0])
    np.testing.assert_array_equal(cem.sample(rng, outside, std, LO, HI, 4, uniform=False)[0], [1.0, -1.0, 15.0])


def test_sample_is_reproducible_from_the_generator():
    a = cem.sample(np.random.default_rng(3), LO, HI - LO, LO, HI, 8, uniform=False)
    b = cem.sample(np.random.default_rng(3), LO, HI - LO, LO, HI, 8, uniform=False)
    np.testing.assert_array_equal(a, b)


def test_update_moves_to_the_elites():
    xs = np.array([[0.1, 0.0, 11.0], [0.9, 0.5, 19.0], [0.8, 0.4, 18.0], [0.2, -0.5, 12.0]])
    scores = [0.0, 2.0, 1.0, 0.5]
    mean, std = np.full(3, 0.5), np.full(3, 0.3)
    m, s = cem.update(xs, scores, mean, std, LO, HI, elites=2, smoothing=1.0, min_std_fraction=0.0)
    np.testing.assert_allclose(m, xs[[1, 2]].mean(0))
    np.testing.assert_allclose(s, xs[[1, 2]].std(0))
    m, s = cem.update(xs, scores, mean, std, LO, HI, elites=2, smoothing=0.5, min_std_fraction=0.2)
    np.testing.assert_allclose(m, 0.5 * xs[[1, 2]].mean(0) + 0.5 * mean)
    assert np.all(s >= 0.2 * (HI - LO) - 1e-12)  # the floor: a search never collapses to a point


def test_equal_scores_keep_the_order_or_break_ties_at_random():
    xs = np.arange(12.0).reshape(4, 3)
    m, _ = cem.update(xs, [1.0] * 4, xs[0], np.ones(3), LO, HI, elites=1, smoothing=1.0, min_std_fraction=0.0)
    np.testing.assert_array_equal(m, xs[0])  # stable: the first sampled wins a tie
    picked = {tuple(cem.update(xs, [1.0] * 4, xs[0], np.ones(3), LO, HI, elites=1, smoothing=1.0,
                               min_std_fraction=0.0, tie_break=np.random.default_rng(k))[0]) for k in range(20)}
    assert len(picked) > 1  # unbiased elites: any of the tied candidates can lead


def test_the_lift_score_of_an_episode():
    from adadex.algos.episode_score import lift_score

    assert lift_score(True, 0.0, 0.2, 0.5) == 1.0 == lift_score(True, 0.3, 0.2, 0.5, lift_floor=0.02)
    assert lift_score(False, 0.1, 0.2, 0.5) == 0.25  # half the success height: half the credit
    assert lift_score(False, 0.4, 0.2, 0.5) == 0.5  # the credit is capped below a success
    assert lift_score(False, -0.01, 0.2, 0.5) == 0.0  # tipped or sank: nothing
    assert lift_score(False, 0.01, 0.2, 0.5, lift_floor=0.02) == 0.0  # a push or a tilt, below the floor
    assert lift_score(False, float("nan"), 0.2, 0.5, lift_floor=0.02) == 0.0
