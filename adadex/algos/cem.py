"""The cross-entropy method over a box, shared by the edit search (adadex.algos.edit_search) and reference
refinement (adadex.algos.refine): sample a generation, then move the Gaussian to its elites.

Each caller owns its loop (what a candidate is, how it is scored, when to restart or stop); this module owns the
two steps every generation takes, so both searches sample and update alike.
"""

from __future__ import annotations

import numpy as np


def sample(rng: np.random.Generator, mean: np.ndarray, std: np.ndarray, lo: np.ndarray, hi: np.ndarray,
           population: int, uniform: bool) -> np.ndarray:
    """[population, d] candidates in [lo, hi]: uniform over the box (`uniform`) or the Gaussian (mean, std)
    clipped to it; the first is always the current mean (clipped), so a generation never loses it."""
    if uniform:
        xs = lo + (hi - lo) * rng.random((population, len(lo)))
    else:
        xs = np.clip(mean + std * rng.standard_normal((population, len(lo))), lo, hi)
    xs[0] = np.clip(mean, lo, hi)
    return xs


def update(xs: np.ndarray, scores, mean: np.ndarray, std: np.ndarray, lo: np.ndarray, hi: np.ndarray, elites: int,
           smoothing: float, min_std_fraction: float, tie_break: np.random.Generator | None = None
           ) -> tuple[np.ndarray, np.ndarray]:
    """The next (mean, std): the `elites` best-scoring candidates' mean and std, blended with the old ones by
    `smoothing` (1.0: replaced), the std kept >= min_std_fraction x the box width. Equal scores keep the sampling
    order, or a random one from `tie_break` (unbiased elites when many candidates score alike, e.g. all 0)."""
    neg = -np.asarray(scores, dtype=float)
    if tie_break is None:
        order = np.argsort(neg, kind="stable")
    else:
        perm = tie_break.permutation(len(neg))
        order = perm[np.argsort(neg[perm], kind="stable")]
    elite = xs[order[:elites]]
    new_mean = smoothing * elite.mean(0) + (1 - smoothing) * mean
    new_std = np.maximum(smoothing * elite.std(0) + (1 - smoothing) * std, min_std_fraction * (hi - lo))
    return new_mean, new_std
