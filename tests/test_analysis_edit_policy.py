"""Issue 18's table: per-env edit-policy rows beside the baselines, the mean, and an acceptance check that only says
"met" when all 8 envs have 3 seeds within the step limit."""

import json

import numpy as np
import pandas as pd

from adadex.analysis import aggregate as agg
from adadex.analysis import edit_policy_table as ept
from adadex.analysis import paper


def _policy_run(results_tree, res, env, seed, test, steps=200_000, budget="edit_policy_200k"):
    d = results_tree.write_run(res, "beyond", "edit_policy_yaw", env, seed, test, budget=budget, steps=steps)
    m = json.loads((d / "metrics.json").read_text())
    m.update(first_success_step=100 + seed, steps_to_test_80=10_000 * (seed + 1), test_wide_success_rate=test - 0.1,
             test_sigma=1.0, test_episodes=20)
    (d / "metrics.json").write_text(json.dumps(m))
    c = pd.read_csv(d / "curve.csv")
    c["test_success_rate"] = [0.5 if i % 5 == 0 else None for i in range(len(c))]
    c.to_csv(d / "curve.csv", index=False)
    return d


def _baseline(results_tree, res, kind, env, test, of="edit_policy_yaw"):
    d = results_tree.write_run(res, "beyond", f"baseline_{kind}", env, 0, test, steps=0, curve=False)
    m = json.loads((d / "metrics.json").read_text())
    m.update(baseline_of=of, baseline_policy=kind)
    (d / "metrics.json").write_text(json.dumps(m))


def test_rows_mean_and_incomplete_acceptance(tmp_path, results_tree):
    res = tmp_path / "results"
    for seed, t in enumerate((0.9, 1.0, 0.8)):
        _policy_run(results_tree, res, "mustard_pose1", seed, t)
    _policy_run(results_tree, res, "sugar_pose1", 0, 0.6)
    _baseline(results_tree, res, "zero", "mustard_pose1", 0.7)
    _baseline(results_tree, res, "random", "mustard_pose1", 0.2)
    _baseline(results_tree, res, "zero", "sugar_pose1", 0.55, of="edit_policy")  # another variant's baseline: not ours
    results_tree.write_run(res, "beyond", "ours_fixed", "mustard_pose1", 0, 0.0, steps=240_000)
    results = agg.load_results(res)
    runs = ept.policy_runs(results)
    assert len(runs) == 4 and list(runs["seed"]) == [0, 1, 2, 0]
    md = ept.table_md(results)
    row = next(line for line in md.splitlines() if line.startswith("| mustard_pose1 |"))
    assert "| 3 |" in row and "**90 +- 10 %**" in row and "70 % / 20 %" in row and "10k, 20k, 30k" in row
    assert "61.45 %" in row and "0 % (1 run, <= 240k" in row
    sugar = next(line for line in md.splitlines() if line.startswith("| sugar_pose1 |"))
    assert "- / -" in sugar  # the baseline of another variant is not shown
    assert "not run" in next(line for line in md.splitlines() if line.startswith("| bleach_pose2 |"))
    assert "**mean over the 2 envs run**" in md and "**75.0 %**" in md
    assert "**Acceptance (the edit policy's goal): incomplete.**" in md and "sugar_pose1 (1)" in md
    assert ept.figure(results, tmp_path / "fig").is_file()


def test_acceptance_verdicts():
    t1 = paper.env_table(paper.TABLE1)
    avg = t1[("ours", "avg")]
    rows = [{"env": e, "seed": s, "test": 0.9, "total_steps": 200_000.0} for e in paper.ENVS for s in range(3)]
    assert ept.acceptance(pd.DataFrame(rows), avg)["verdict"] == "met"
    low = [dict(r, test=0.8) for r in rows]
    assert ept.acceptance(pd.DataFrame(low), avg)["verdict"] == "not met"
    over = [dict(r, total_steps=3e6) if r["env"] == "sugar_pose2" else r for r in rows]
    acc = ept.acceptance(pd.DataFrame(over), avg)
    assert acc["verdict"] == "incomplete" and acc["over_budget"] == ["sugar_pose2"]
    assert ept.acceptance(pd.DataFrame(rows[:-1]), avg)["verdict"] == "incomplete"


def test_env_mean_interval_brackets_the_mean_and_keeps_every_env():
    per_env = [np.array([1.0, 1.0, 1.0]), np.array([0.2, 0.4, 0.6])]
    lo, hi = ept.env_mean_ci(per_env)
    assert lo < 0.7 < hi  # the mean of the env means
    assert lo >= (1.0 + 0.2) / 2 and hi <= (1.0 + 0.6) / 2  # env 1 is in every draw; env 2 resamples its seeds
    assert ept.env_mean_ci(per_env) == (lo, hi)  # deterministic
    assert ept.env_mean_ci([np.array([0.5])]) == (0.5, 0.5)


def test_closed_loop_rows_stand_beside_their_own_zero_residual(tmp_path, results_tree):
    res = tmp_path / "results"
    _policy_run(results_tree, res, "cracker_pose1", 0, 0.7)
    d = results_tree.write_run(res, "beyond", "edit_policy_yaw_residual", "cracker_pose1", 0, 0.6, budget="residual",
                               steps=60_000)
    m = json.loads((d / "metrics.json").read_text())
    m.update(pretrain_steps=200_000)
    (d / "metrics.json").write_text(json.dumps(m))
    _baseline(results_tree, res, "zero", "cracker_pose1", 0.35)  # the edit policy's own baseline: not this one
    for kind, v in (("zero", 0.85), ("random", 0.45)):
        b = results_tree.write_run(res, "beyond_residual_baselines", f"baseline_{kind}", "cracker_pose1", 0, v, steps=0,
                                   curve=False)
        mb = json.loads((b / "metrics.json").read_text())
        mb.update(baseline_of="edit_policy_yaw_residual", baseline_policy=kind)
        (b / "metrics.json").write_text(json.dumps(mb))
    md = ept.table_md(agg.load_results(res))
    assert "| cracker_pose1 | 0 | `edit_policy_yaw_residual` | 260k | **60 %** | 85 % | 45 % |" in md
    assert ept.residual_md(agg.load_results(tmp_path / "none")) == ""


def test_the_interval_over_poses_within_seeds_is_wider_than_over_seeds_alone():
    """Issue 35 item 4: with every seed's 20 episode outcomes kept, the interval resamples them within each seed
    too; seeds that all score 50 % have no seed spread, only the poses' binomial noise."""
    half = [np.array([1.0] * 10 + [0.0] * 10)] * 3
    assert ept.env_mean_ci([np.array([0.5, 0.5, 0.5])]) == (0.5, 0.5)
    lo, hi = ept.env_mean_ci_poses([half])
    assert lo < 0.45 and hi > 0.55 and lo < 0.5 < hi
    assert ept.env_mean_ci_poses([half]) == (lo, hi)  # deterministic
    assert ept.env_mean_ci_poses([[np.ones(20)] * 3, [np.zeros(20)] * 3]) == (0.5, 0.5)  # no noise where none is
    rows = [{"env": e, "seed": s, "test": 0.5, "total_steps": 2e5, "test_episodes_outcomes": list(half[0])}
            for e in ("mustard_pose1", "sugar_pose1") for s in range(3)]
    acc = ept.acceptance(pd.DataFrame(rows), 85.0, envs=("mustard_pose1", "sugar_pose1"))
    assert "poses within each seed" in acc["ci_over"] and acc["ci_pct"][0] < 50 < acc["ci_pct"][1]


def test_baselines_of_another_sweep_are_not_shown(tmp_path, results_tree):
    """The real-conditions sweep's baselines (other poses, another protocol) stay out of this table's columns."""
    res = tmp_path / "results"
    _policy_run(results_tree, res, "mustard_pose1", 0, 0.9)
    _baseline(results_tree, res, "zero", "mustard_pose1", 0.7)
    d = results_tree.write_run(res, "real_conditions", "baseline_zero", "mustard_pose1", 0, 0.1, steps=0, curve=False)
    m = json.loads((d / "metrics.json").read_text())
    m.update(baseline_of="edit_policy_yaw", baseline_policy="zero")
    (d / "metrics.json").write_text(json.dumps(m))
    md = ept.table_md(agg.load_results(res))
    row = next(line for line in md.splitlines() if line.startswith("| mustard_pose1 |"))
    assert "70 % / -" in row  # the beyond sweep's zero edit alone, not averaged with the other sweep's 10 %
