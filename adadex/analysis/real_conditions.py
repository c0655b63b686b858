"""The 40-run table: the edit policy under a real robot's conditions, 8 envs x 5 seeds at sigma = 1.

Reads sweep `real_conditions` (`python run.py -m +sweep=real_conditions`, conf/sweep/real_conditions.yaml): every run
starts the robot at the pre-approach start (no pose of the range redrawn: the start check counts violations, 0
expected), reads a pose estimate (edit_policy.pose_estimate_noise), and is tested once on the final pose split (poses
no development step used) with the 2 s hold. Per env: the seeds run, steps per run, the held rate with the estimate (the
headline), with the exact pose, the latched rate (lifted at some step), the held rate at 1.5x the range, the zero and
the random edit on the same poses (held), the start violations. Then the mean over envs with a stratified bootstrap
interval (seeds resampled within each env, test poses within each seed) and the acceptance check of the goal.
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd

from adadex.analysis import aggregate as agg
from adadex.analysis import claims, paper
from adadex.analysis.edit_policy_table import _metrics, _pct

SWEEP = "real_conditions"
REFERENCE = "v4"  # the reference label of the sweep's env.reference (conf/start/preapproach.yaml)
EXP = "edit_policy_yaw"
GOAL_SEEDS = 5
GOAL_MAX_STEPS = 1_000_000  # per run, every step that decides the result counted
GOAL_MEAN = 0.95  # mean held rate over the 8 envs (DemoGrasp's 95 % with one demonstration per object)
GOAL_ENV_MIN = 0.85  # no env under this
MIN_POSES = 100  # test poses per seed
COMMAND = "python run.py -m +sweep=real_conditions"
INTERVAL_DRAWS = 2_000  # bootstrap resamples of the interval (each a resample of 40 x 100 outcomes)


def _rate(m: dict, key: str) -> float:
    v = m.get(key)
    return math.nan if v is None else float(v)


def runs(results: agg.Results, exp: str = EXP, sweep: str = SWEEP) -> pd.DataFrame:
    """One row per (env, seed) of `exp` in `sweep`, with its baselines' held rates on the same poses."""
    ok = results.ok
    base: dict[tuple[str, str, int, str], float] = {}  # keyed by reference too: a replaced grasp's cells stay beside
    for r in ok[(ok["sweep"] == sweep) & ok["exp"].isin(["baseline_zero", "baseline_random"])].itertuples():
        m = _metrics(results, r)
        if m.get("baseline_of") == exp:
            base[(r.exp.removeprefix("baseline_"), r.env, int(r.seed), r.reference)] = _rate(m, "test_held_rate")
    rows = []
    for r in ok[(ok["sweep"] == sweep) & (ok["exp"] == exp)].itertuples():
        m = _metrics(results, r)
        seed = int(r.seed)
        rows.append({
            "env": r.env, "seed": seed, "total_steps": float(m["total_steps"]), "held": _rate(m, "test_held_rate"),
            "exact_held": _rate(m, "test_exact_held_rate"), "latched": _rate(m, "test_success_rate"),
            "wide_held": _rate(m, "test_wide_held_rate"), "episodes": int(m.get("test_episodes", 0)),
            "held_episodes": list(m.get("test_held_episodes") or []), "split": m.get("test_pose_split"),
            "noise": list(m.get("test_pose_estimate_noise") or [0.0, 0.0]),
            "violations": int(m.get("test_start_violations", 0) or 0), "redraws": int(m.get("test_start_redraws", 0) or 0),
            "zero_held": base.get(("zero", r.env, seed, r.reference), math.nan),
            "random_held": base.get(("random", r.env, seed, r.reference), math.nan),
            "reference": r.reference, "git_commit": r.git_commit, "dirty": bool(r.dirty)})
    df = pd.DataFrame(rows)
    return df if df.empty else df.sort_values(["env", "seed"], kind="mergesort").reset_index(drop=True)


def problems(df: pd.DataFrame) -> list[str]:
    """Why the table's runs do not meet the protocol: each run on the final split with >= MIN_POSES poses, a pose
    estimate, no pose redrawn and no start violation, the held episodes recorded, a clean tree."""
    out = []
    for r in df.itertuples():
        name = f"{r.env}/seed_{r.seed}"
        if r.split != "final":
            out.append(f"{name}: tested on the {r.split or 'development'} pose split, not the final one")
        if r.episodes < MIN_POSES:
            out.append(f"{name}: {r.episodes} test poses (< {MIN_POSES})")
        if not any(float(v) > 0 for v in r.noise):
            out.append(f"{name}: read the exact pose (no pose estimate)")
        if r.redraws or r.violations:
            out.append(f"{name}: {r.redraws} poses redrawn, {r.violations} start violations (0 expected)")
        if len(r.held_episodes) != r.episodes:
            out.append(f"{name}: {len(r.held_episodes)} held outcomes recorded for {r.episodes} episodes")
        if r.dirty:
            out.append(f"{name}: made from a dirty tree ({r.git_commit})")
    return out


def verdict(df: pd.DataFrame) -> tuple[str, list[str]]:
    """'met' / 'not met' / 'incomplete' for the goal (8 envs x GOAL_SEEDS seeds, each <= GOAL_MAX_STEPS, mean held >=
    GOAL_MEAN, no env under GOAL_ENV_MIN, every run by the protocol) and the reasons."""
    why = problems(df)
    seeds = df.groupby("env")["seed"].nunique() if not df.empty else pd.Series(dtype=int)
    short = [f"{e} ({int(seeds.get(e, 0))})" for e in paper.ENVS if int(seeds.get(e, 0)) < GOAL_SEEDS]
    if short:
        why.append(f"envs with fewer than {GOAL_SEEDS} seeds: " + ", ".join(short))
    over = df[df["total_steps"] > GOAL_MAX_STEPS] if not df.empty else df
    why += [f"{r.env}/seed_{r.seed}: {r.total_steps:.0f} steps (> {GOAL_MAX_STEPS:,})" for r in over.itertuples()]
    if short or why:
        return "incomplete", why
    per_env = df.groupby("env")["held"].mean()
    low = [f"{e} {100 * v:.1f} %" for e, v in per_env.items() if v < GOAL_ENV_MIN]
    mean = float(per_env.mean())
    if mean >= GOAL_MEAN and not low:
        return "met", []
    return "not met", ([f"mean {100 * mean:.1f} % < {100 * GOAL_MEAN:.0f} %"] if mean < GOAL_MEAN else []) + (
        [f"envs under {100 * GOAL_ENV_MIN:.0f} %: " + ", ".join(low)] if low else [])


def split_current(df: pd.DataFrame) -> tuple[pd.DataFrame, pd.DataFrame]:
    """(runs on the env's shipped pre-approach reference, runs on another one): a run made before its env's reference
    was replaced is history, listed, not counted."""
    if df.empty:
        return df, df
    now = df["reference"] == REFERENCE
    return df[now].reset_index(drop=True), df[~now].reset_index(drop=True)


def table_md(results: agg.Results, exp: str = EXP, sweep: str = SWEEP) -> str:
    df, history = split_current(runs(results, exp, sweep))
    head = ["env", "seeds", "steps per run", "**held, pose estimate**", "held, exact pose", "lifted at some step",
            "held at 1.5x range", "zero edit: held", "random edit: held", "start violations"]
    lines = [f"# The edit policy (`{exp}`) under a real robot's conditions (sweep `{sweep}`)", "",
             "Sigma = 1 (the paper's +-5 cm / +-30 deg), the pre-approach start (no pose redrawn), the policy reading a "
             "pose estimate, tested once on the final pose split, held = still >= 0.20 m after the 2 s hold; mean +- "
             f"sd over seeds. Made by `{COMMAND}`; the baselines by `python -m adadex.rl.baselines --policy zero|random "
             f"+sweep={sweep} +exp={exp} env=<env> seed=<k>`.", "",
             "| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for env in paper.ENVS:
        e = df[df["env"] == env] if not df.empty else df
        if e.empty:
            lines.append(f"| {env} | 0 | not run | - | - | - | - | - | - | - |")
            continue
        steps = sorted({f"{s / 1e3:.0f}k" for s in e["total_steps"]})
        lines.append(f"| {env} | {len(e)} | {', '.join(steps)} | **{_pct(e['held'], nd=1)}** | {_pct(e['exact_held'], nd=1)} | "
                     f"{_pct(e['latched'], nd=1)} | {_pct(e['wide_held'], nd=1)} | {_pct(e['zero_held'], nd=1)} | "
                     f"{_pct(e['random_held'], nd=1)} | {int(e['violations'].sum())} |")
    if not df.empty:
        per_env = df.groupby("env")
        outcomes = {env: [np.asarray(h, dtype=float) for h in g["held_episodes"]] for env, g in per_env}
        lo, hi = claims.stratified_ci(outcomes, draws=INTERVAL_DRAWS)
        mean = float(per_env["held"].mean().mean())
        ci = "" if math.isnan(lo) else f" (95 % interval {100 * lo:.1f}-{100 * hi:.1f} %)"
        cols = [float(per_env[c].mean().mean()) for c in ("exact_held", "latched", "wide_held", "zero_held", "random_held")]
        cells = ["-" if math.isnan(v) else f"{100 * v:.1f} %" for v in cols]
        lines.append(f"| **mean over the {df['env'].nunique()} envs run** | {len(df)} | "
                     f"{int(df['total_steps'].sum()):,} in all | **{100 * mean:.1f} %**{ci} | " + " | ".join(cells) +
                     f" | {int(df['violations'].sum())} |")
    state, why = verdict(df)
    lines += ["", f"**Goal ({GOAL_SEEDS} seeds x 8 envs, <= {GOAL_MAX_STEPS:,} steps per run, mean held >= "
              f"{100 * GOAL_MEAN:.0f} %, no env under {100 * GOAL_ENV_MIN:.0f} %): {state}.**"]
    lines += [f"- {w}" for w in why]
    if not history.empty:
        lines += ["", f"Not counted: {len(history)} run(s) on a reference their env no longer ships (made before it was "
                  "replaced): " + ", ".join(f"{r.env}/seed_{r.seed} ({r.reference})" for r in history.itertuples()) + "."]
    lines.append("")
    lines.append(f"The interval resamples the seeds within each env and the test poses within each seed ({INTERVAL_DRAWS:,} "
                 "draws, adadex.analysis.claims.stratified_ci).")
    return "\n".join(lines) + "\n"
