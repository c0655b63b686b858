"""Minimum-jerk post-processing of a joint sequence.

A discrete minimum-jerk fit in the sense of Todorov & Jordan (1998), as DexMV applies it: per joint,

    min_x ||x - y||^2 + lam * ||D3 x||^2   s.t. x_0 = y_0, x_{T-1} = y_{T-1},

with D3 the third-difference operator (jerk per frame^3). Its frequency response (interior, infinite
sequence) is 1 / (1 + lam * (2 sin(pi f / fps))^6); the setting is the half-gain cut-off f_c in Hz,
lam = (2 sin(pi f_c / fps))^-6, so one setting smooths 30 and 60 fps demos alike.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class SmoothSettings:
    # Project choice: half-gain cut-off (Hz). Grasp motions take ~1-3 s; 4 Hz keeps them (IK residual
    # after smoothing <= 5 mm / 2 deg on every shipped demo; 3 Hz came within 25% of that) and removes
    # frame-to-frame jitter of the hand tracking / per-frame optimisation.
    cutoff_hz: float = 4.0
    enabled: bool = True


def third_difference(T: int) -> np.ndarray:
    D = np.zeros((max(T - 3, 0), T))
    for i in range(T - 3):
        D[i, i : i + 4] = (-1.0, 3.0, -3.0, 1.0)
    return D


def jerk_lambda(fps: float, cutoff_hz: float) -> float:
    w = np.pi * min(cutoff_hz / float(fps), 0.5)
    return float((2.0 * np.sin(w)) ** -6)


def min_jerk_smooth(y: np.ndarray, fps: float, settings: SmoothSettings | None = None) -> np.ndarray:
    """y [T, D] -> smoothed [T, D] with the first and last rows unchanged."""
    s = settings or SmoothSettings()
    y = np.asarray(y, dtype=np.float64)
    T = y.shape[0]
    if not s.enabled or T < 5:
        return y.copy()
    lam = jerk_lambda(fps, s.cutoff_hz)
    D = third_difference(T)
    A = np.eye(T) + lam * (D.T @ D)
    f = np.arange(1, T - 1)
    b = np.array([0, T - 1])
    # stationarity on the free rows: (I + lam D^T D)_ff x_f = y_f - (lam D^T D)_fb y_b
    rhs = y[f] - A[np.ix_(f, b)] @ y[b]
    x = y.copy()
    x[f] = np.linalg.solve(A[np.ix_(f, f)], rhs)
    return x


def max_jerk(x: np.ndarray, fps: float) -> float:
    """Largest |third derivative| (units/s^3) over a [T, D] sequence."""
    x = np.asarray(x, dtype=np.float64)
    if x.shape[0] < 4:
        return 0.0
    return float(np.max(np.abs(np.diff(x, n=3, axis=0))) * fps**3)
