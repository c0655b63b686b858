"""Result-tree builders shared by the analysis tests (no tests here; conftest.py's `results_tree` fixture):
metrics.json / curve.csv / config.yaml files in the run contract's layout, with made-up numbers."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd

from adadex.analysis import paper, reference_labels, tables

ENVS = list(paper.ENVS)


# The resolved-config fields the analysis reads (aggregate.CONFIG_COLUMNS) of each preset the fixtures use;
# test_fixture_configs_are_the_presets checks them against the composed presets.
FIXTURE_CONFIG = {
    "ours": ("curriculum", 0.8, "following"), "direct": ("direct", 0.8, "following"),
    "vividex": ("direct", 0.8, "mapping"), "vividex_curriculum": ("curriculum", 0.8, "mapping"),
    **{f"ablation_{a}": ("fixed", 0.8, "following") for a in ("full", "no_traj", "no_contact", "no_height")},
    **{f"zeta_{z}": ("curriculum", z, "following") for z in (0.5, 0.6, 0.7, 0.8, 0.9)},
}


def write_run(root: Path, sweep: str, exp: str, env: str, seed: int, sr: float, budget: str = "cpu",
              steps: int = 200_000, curve: bool = True, trace: bool = False, status: str | None = None,
              zeta: float | None = None, rng: np.random.Generator | None = None, held: float | None | str = "sr",
              current: bool = True) -> Path:
    """One fixture run; `held` is its test_held_rate (default: the same as `sr`; None: not measured, as before
    the held rate existed). `current`: made as a run is today (the env's shipped reference, episodes independent
    of the one before); False: an old run without those records (version-1 reference, before the history fix)."""
    d = root / sweep / exp / env / f"seed_{seed}"
    d.mkdir(parents=True, exist_ok=True)
    rng = rng or np.random.default_rng(seed)
    m = dict(exp=exp, env=env, seed=seed, budget=budget, total_steps=steps, test_success_rate=sr, test_episodes=100,
             wall_clock_s=12.5, git_commit="abc1234def", machine="fixture", versions={"torch": "x"}, config_hash="h", sweep=sweep)
    if held is not None:
        m["test_held_rate"] = sr if held == "sr" else held
    if current:
        now = {v: h for h, v in reference_labels.shipped_labels(env).items()}.get(reference_labels.current_reference_label(env))
        m.update(history_independent_episodes=True, **({"reference_hash": now} if now else {}))
    if status:
        m["status"] = status
        m["error"] = "NaN in simulation"
    sigma_hit = None
    if curve:
        step = np.linspace(0, steps, 41)
        frac = step / steps
        if exp == "direct":
            sigma = np.ones_like(step)
            succ = np.clip(0.5 * sr * (1 - np.exp(-3 * frac)) + rng.normal(0, 0.02, step.size), 0, 1)
        else:
            z = zeta if zeta is not None else 0.5
            start = 0.4
            rise = start + (1 - start) * (0.3 + 0.4 * (1 - z))
            sigma = np.clip((frac - start) / (rise - start), 0, 1)
            base = np.clip(1.3 * frac / start, 0, 1) * 0.95
            succ = np.where(frac < start, base, np.where(sigma < 1, z + 0.05, z + (sr - z) * (frac - rise) / (1 - rise + 1e-9)))
            succ = np.clip(succ + rng.normal(0, 0.02, step.size), 0, 1)
            hit = step[sigma >= 1]
            sigma_hit = float(hit[0]) if hit.size else None
        pd.DataFrame(dict(step=step.astype(int), success_rate=succ, sigma=sigma, demo_progress=np.clip(frac * 1.2, 0, 1),
                          contact_rate=np.clip(frac, 0, 1))).to_csv(d / "curve.csv", index=False)
    if sigma_hit is not None:
        m["sigma_reached_1_step"] = sigma_hit
    if trace:
        t = np.arange(80)
        follow = exp == "ours"
        dist = 0.25 * np.exp(-t / 12) + (0.04 if follow else 0.07) + (0.05 * (t > 40) if follow else 0.0)
        height = np.where(t > 40, (0.25 if follow else 0.02) * np.clip((t - 40) / 30, 0, 1), 0.0)
        pd.DataFrame(dict(step=t, fingertip_dist_pregrasp=dist + rng.normal(0, 0.003, t.size),
                          obj_height=height + rng.normal(0, 0.002, t.size))).to_csv(d / "episode_trace.csv", index=False)
    if exp in FIXTURE_CONFIG:  # as a run since ad91da1 writes it (only the fields the analysis reads)
        mode, z, kind = FIXTURE_CONFIG[exp]
        (d / "config.yaml").write_text(f"curriculum:\n  mode: {mode}\n  zeta: {z}\nreward:\n  kind: {kind}\n")
    (d / "metrics.json").write_text(json.dumps(m))
    return d


def realistic_tree(root: Path, small: bool = False) -> Path:
    """Every table and figure's inputs; `small` keeps 2 envs and 2 seeds (faster, same code paths)."""
    rng = np.random.default_rng(0)
    envs, nseed = (["bleach_pose1", "sugar_pose2"], 2) if small else (ENVS, 3)
    for exp, base in (("vividex", 0.01), ("vividex_curriculum", 0.05), ("ours", 0.8)):
        for env in envs:
            for seed in range(nseed):
                write_run(root, "main_table", exp, env, seed, float(np.clip(base + rng.normal(0, 0.05), 0, 1)),
                          trace=(env == "sugar_pose2" and exp in ("ours", "vividex")), rng=rng)
    for exp, base in (("ablation_no_traj", 0.02), ("ablation_no_contact", 0.4), ("ablation_no_height", 0.5), ("ablation_full", 0.65)):
        for env in envs:
            for seed in range(2):
                write_run(root, "ablation_table", exp, env, seed, float(np.clip(base + rng.normal(0, 0.1), 0, 1)), rng=rng)
    for env in paper.CURRICULUM_ENVS:
        for z in (0.5, 0.7, 0.9):
            for seed in range(nseed):
                write_run(root, "curriculum_figure", f"zeta_{z}", env, seed, 0.6 + 0.3 * z, zeta=z, steps=2_000_000, rng=rng)
        for seed in range(nseed):
            write_run(root, "curriculum_figure", "direct", env, seed, 0.2, steps=2_000_000, rng=rng)
    sel = root / "selection"
    for backend, picks, succ in (("offline", [(7, 18, 0), (25, 0, 0), (0, 25, 0), (0, 0, 25), (0, 0, 25)], [24, 19, 25, 24, 24]),
                                 ("random", [(8, 9, 8), (9, 8, 8), (8, 8, 9), (9, 8, 8), (8, 9, 8)], [11, 16, 16, 6, 13])):
        tasks = {f"T{i + 1}": {"trials": 25, "selected": dict(zip(paper.SKILLS, p)), "success": s} for i, (p, s) in enumerate(zip(picks, succ))}
        (sel / backend).mkdir(parents=True)
        (sel / backend / "selection.json").write_text(json.dumps({"backend": backend, "tasks": tasks, "budget": "cpu", "git_commit": "abc1234def"}))
    exp_dir = root / "deploy" / "sugar_pose2"
    exp_dir.mkdir(parents=True)
    (exp_dir / "trajectory.csv").write_text("t,j1\n0.0,0.1\n")
    (exp_dir / "export.json").write_text("{}")
    return root


def run_build(res: Path, out: Path, **kw) -> dict:
    return tables.build(res, out, sweep_dirs=[], args_line="fixture", **kw)


