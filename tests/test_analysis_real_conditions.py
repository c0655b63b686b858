"""The 40-run table (adadex.analysis.real_conditions): per-env rows from the sweep's runs and their baselines, the mean
with the stratified interval, and a goal verdict that says "met" only for 8 envs x 5 seeds run by the protocol."""

import json

import numpy as np

from adadex.analysis import aggregate as agg
from adadex.analysis import claims, paper
from adadex.analysis import real_conditions as rc


def _v4_hash(env):
    from adadex.analysis.reference_labels import shipped_labels

    return next(h for h, v in shipped_labels(env).items() if v == rc.REFERENCE)


def _run(results_tree, res, env, seed, held, **over):
    n = over.pop("episodes", 100)
    d = results_tree.write_run(res, rc.SWEEP, rc.EXP, env, seed, min(1.0, held + 0.02), budget="edit_policy_200k",
                               steps=over.pop("steps", 200_000), held=held)
    m = json.loads((d / "metrics.json").read_text())
    k = int(round(held * n))
    m.update(test_episodes=n, test_held_episodes=[1] * k + [0] * (n - k), test_exact_held_rate=min(1.0, held + 0.01),
             test_wide_held_rate=held - 0.1, test_pose_split="final", test_pose_estimate_noise=[5.0, 3.0],
             test_start_violations=0, test_start_redraws=0, test_sigma=1.0, reference_hash=_v4_hash(env))
    m.update(over)
    (d / "metrics.json").write_text(json.dumps(m))


def _baseline(results_tree, res, kind, env, seed, held, reference_hash=None):
    d = results_tree.write_run(res, rc.SWEEP, f"baseline_{kind}", env, seed, held, steps=0, curve=False)
    m = json.loads((d / "metrics.json").read_text())
    m.update(baseline_of=rc.EXP, baseline_policy=kind, reference_hash=reference_hash or _v4_hash(env))  # as its run's
    (d / "metrics.json").write_text(json.dumps(m))


def test_full_sweep_meets_the_goal_and_the_table_reads_every_column(tmp_path, results_tree):
    res = tmp_path / "results"
    for env in paper.ENVS:
        for seed in range(5):
            _run(results_tree, res, env, seed, 0.97 if seed % 2 else 0.95)
    _baseline(results_tree, res, "zero", "mustard_pose1", 0, 0.6)
    _baseline(results_tree, res, "random", "mustard_pose1", 0, 0.1)
    results = agg.load_results(res)
    df = rc.runs(results)
    assert len(df) == 40 and rc.verdict(df) == ("met", [])
    md = rc.table_md(results)
    row = next(line for line in md.splitlines() if line.startswith("| mustard_pose1 |"))
    assert "| 5 | 200k | **95.8 +- 1 %** | 96.8 +- 1 % |" in row and "| 60.0 % | 10.0 % | 0 |" in row
    mean = next(line for line in md.splitlines() if line.startswith("| **mean over the 8 envs run**"))
    assert "**95.8 %** (95 % interval" in mean and "8,000,000 in all" in mean
    assert "): met.**" in md


def test_incomplete_and_off_protocol_runs_are_named(tmp_path, results_tree):
    res = tmp_path / "results"
    _run(results_tree, res, "sugar_pose2", 0, 0.9, test_pose_split="development")
    _run(results_tree, res, "sugar_pose2", 1, 0.9, episodes=20, test_start_redraws=3)
    _run(results_tree, res, "sugar_pose1", 0, 1.0, test_pose_estimate_noise=[0.0, 0.0], steps=1_200_000)
    results = agg.load_results(res)
    state, why = rc.verdict(rc.runs(results))
    text = "\n".join(why)
    assert state == "incomplete"
    assert "sugar_pose2/seed_0: tested on the development pose split" in text
    assert "sugar_pose2/seed_1: 20 test poses (< 100)" in text and "3 poses redrawn" in text
    assert "sugar_pose1/seed_0: read the exact pose" in text and "1200000 steps (> 1,000,000)" in text
    assert "mustard_pose1 (0)" in text and "sugar_pose2 (2)" in text
    md = rc.table_md(results)
    assert "| bleach_pose1 | 0 | not run |" in md and "): incomplete.**" in md


def test_a_low_env_fails_the_goal_even_when_the_mean_passes(tmp_path, results_tree):
    res = tmp_path / "results"
    for env in paper.ENVS:
        for seed in range(5):
            _run(results_tree, res, env, seed, 0.8 if env == "cracker_pose1" else 1.0)
    state, why = rc.verdict(rc.runs(agg.load_results(res)))
    assert state == "not met" and why == ["envs under 85 %: cracker_pose1 80.0 %"]


def test_stratified_interval():
    same = {"a": [np.ones(50), np.ones(50)], "b": [np.zeros(50)]}
    assert claims.stratified_ci(same, draws=500) == (0.5, 0.5)  # no spread within seeds or between them
    g = np.random.default_rng(0)
    within = {"a": [g.random(100) < 0.8 for _ in range(5)]}  # seeds that agree: only the poses' spread
    between = {"a": [np.ones(100), np.ones(100), np.zeros(100), np.ones(100), np.ones(100)]}  # same mean, seeds differ
    lo_w, hi_w = claims.stratified_ci(within, draws=2000)
    lo_b, hi_b = claims.stratified_ci(between, draws=2000)
    assert lo_w < 0.8 < hi_w and lo_b < 0.8 < hi_b
    assert (hi_b - lo_b) > 2 * (hi_w - lo_w)  # resampling seeds carries their disagreement


def test_a_run_on_a_replaced_reference_is_history_not_counted(tmp_path, results_tree):
    res = tmp_path / "results"
    _run(results_tree, res, "sugar_pose2", 0, 0.9)
    _run(results_tree, res, "sugar_pose2", 1, 0.5, reference_hash="0123456789abcdef")
    df, history = rc.split_current(rc.runs(agg.load_results(res)))
    assert list(df["seed"]) == [0] and list(history["seed"]) == [1]
    md = rc.table_md(agg.load_results(res))
    row = next(line for line in md.splitlines() if line.startswith("| sugar_pose2 |"))
    assert "| 1 | 200k | **90.0" in row
    assert "Not counted: 1 run(s) on a reference their env no longer ships" in md and "sugar_pose2/seed_1 (0123456789ab)" in md


def test_a_replaced_grasp_cell_kept_beside_the_new_one_keeps_its_own_baselines(tmp_path, results_tree):
    """A replaced grasp's cells move aside (results/real_conditions/replaced/...) with their baselines; the new cell
    of the same env and seed reads its own baselines, the old one is history."""
    import shutil

    res, old = tmp_path / "results", tmp_path / "old"
    _run(results_tree, res, "sugar_pose2", 0, 0.9)
    _baseline(results_tree, res, "zero", "sugar_pose2", 0, 0.6)
    _run(results_tree, old, "sugar_pose2", 0, 0.5, reference_hash="0123456789abcdef")
    _baseline(results_tree, old, "zero", "sugar_pose2", 0, 0.2, reference_hash="0123456789abcdef")
    shutil.copytree(old / rc.SWEEP, res / rc.SWEEP / "replaced" / "v4-first")
    df, history = rc.split_current(rc.runs(agg.load_results(res)))
    assert list(df["zero_held"]) == [0.6] and list(history["zero_held"]) == [0.2]
