"""claims.md / claims.csv: every verdict computed from results, deterministic, never across budgets."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest
from scipy.stats import spearmanr

from adadex.analysis import aggregate as agg
from adadex.analysis import claims

VERDICTS = {claims.HOLDS, claims.DOES_NOT_HOLD, claims.NOT_TESTABLE}


def _frame(root) -> pd.DataFrame:
    return claims.claims_frame(agg.load_results(root))


def _line(df: pd.DataFrame, start: str) -> pd.Series:
    rows = df[df["claim"].str.startswith(start)]
    assert len(rows) == 1, (start, rows)
    return rows.iloc[0]


def _table1(write_run, root, ours: list[float], mapping: list[float], budget: str = "cpu", map_budget: str | None = None) -> None:
    for i, (a, b) in enumerate(zip(ours, mapping)):
        env, seed = ("mustard_pose1", "sugar_pose1")[i % 2], i // 2
        write_run(root, "main_table", "ours", env, seed, a, budget=budget, curve=False)
        write_run(root, "main_table", "vividex_curriculum", env, seed, b, budget=map_budget or budget, curve=False)


def test_claims_files_written_with_the_issues_columns(tmp_path, results_tree):
    out = tmp_path / "out"
    results_tree.run_build(results_tree.realistic_tree(tmp_path / "results", small=True), out)
    csv = pd.read_csv(out / "claims.csv")
    assert list(csv.columns) == ["claim", "paper_evidence", "suite_value", "n_seeds", "budget", "verdict", "test"]
    assert set(csv["verdict"]) <= VERDICTS and len(csv) >= 10
    md = (out / "claims.md").read_text()
    assert "| claim | paper | this suite |" in md and "85.12" in md  # Table I's paper average, read from the CSV
    first = (out / "claims.md").read_bytes(), (out / "claims.csv").read_bytes()
    results_tree.run_build(tmp_path / "results", out)
    assert ((out / "claims.md").read_bytes(), (out / "claims.csv").read_bytes()) == first


def test_paired_verdict_follows_the_data(tmp_path, results_tree):
    _table1(results_tree.write_run, tmp_path / "a", [0.8, 0.7, 0.9, 0.6], [0.1, 0.0, 0.2, 0.1])
    line = _line(_frame(tmp_path / "a"), "trajectory following beats trajectory mapping (both")
    assert line["verdict"] == claims.HOLDS and line["n_seeds"] == 2 and line["budget"] == "cpu"
    assert "difference +65.0" in line["suite_value"]
    _table1(results_tree.write_run, tmp_path / "b", [0.1, 0.0, 0.2, 0.1], [0.8, 0.7, 0.9, 0.6])
    assert _line(_frame(tmp_path / "b"), "trajectory following beats trajectory mapping (both")["verdict"] == claims.DOES_NOT_HOLD
    _table1(results_tree.write_run, tmp_path / "c", [0.0] * 4, [0.0] * 4)
    line = _line(_frame(tmp_path / "c"), "trajectory following beats trajectory mapping (both")
    assert line["verdict"] == claims.NOT_TESTABLE and "every run at 0 %" in line["suite_value"]
    _table1(results_tree.write_run, tmp_path / "d", [0.8, 0.7], [0.1, 0.0])
    assert _line(_frame(tmp_path / "d"), "trajectory following beats trajectory mapping (both")["verdict"] == claims.NOT_TESTABLE


def test_no_pairs_across_budgets(tmp_path, results_tree):
    _table1(results_tree.write_run, tmp_path, [0.8, 0.7, 0.9, 0.6], [0.1, 0.0, 0.2, 0.1], budget="cpu", map_budget="cpu_1m")
    line = _line(_frame(tmp_path), "trajectory following beats trajectory mapping (both")
    assert line["verdict"] == claims.NOT_TESTABLE and "no paired runs" in line["suite_value"]


def test_zeta_claims_read_the_curves(tmp_path, results_tree):
    # results_tree.write_run's curriculum curves reach sigma = 1 earlier for a higher zeta: the claim "later" must not hold
    for z in (0.5, 0.7, 0.9):
        for seed in range(2):
            results_tree.write_run(tmp_path, "curriculum_figure", f"zeta_{z}", "sugar_pose1", seed, 0.3 + 0.5 * z, zeta=z, steps=1_000_000)
    df = _frame(tmp_path)
    assert _line(df, "a higher zeta reaches sigma = 1 later")["verdict"] == claims.DOES_NOT_HOLD
    assert _line(df, "a higher zeta learns more efficiently")["verdict"] == claims.HOLDS
    # no run reaches sigma = 1: the timing claim has nothing to rank
    for p in tmp_path.rglob("metrics.json"):
        m = json.loads(p.read_text())
        m.pop("sigma_reached_1_step", None)
        p.write_text(json.dumps(m))
    for p in tmp_path.rglob("curve.csv"):
        c = pd.read_csv(p)
        c["sigma"] = np.minimum(c["sigma"], 0.5)
        c.to_csv(p, index=False)
    assert _line(_frame(tmp_path), "a higher zeta reaches sigma = 1 later")["verdict"] == claims.NOT_TESTABLE


def test_selection_not_testable_without_executed_skills(tmp_path):
    for backend in ("offline", "random"):
        d = tmp_path / "selection" / backend
        d.mkdir(parents=True)
        tasks = {t: {"trials": 2, "success": None, "per_trial": [{"success": None}] * 2} for t in ("T1", "T2", "T3", "T4", "T5")}
        (d / "selection.json").write_text(json.dumps({"backend": backend, "tasks": tasks, "policies": "none"}))
    line = _line(_frame(tmp_path), "selection (offline)")
    assert line["verdict"] == claims.NOT_TESTABLE and "not executed" in line["suite_value"]


def test_empty_results_give_one_not_testable_line_per_claim(tmp_path):
    df = _frame(tmp_path)
    assert set(df["verdict"]) == {claims.NOT_TESTABLE} and df["claim"].is_unique


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_spearman_matches_scipy(seed):
    rng = np.random.default_rng(seed)
    x, y = rng.choice([0.5, 0.7, 0.9], 12), rng.integers(0, 5, 12).astype(float)
    assert claims.spearman(x, y) == pytest.approx(spearmanr(x, y).statistic)
    assert np.isnan(claims.spearman(x, np.ones(12)))
