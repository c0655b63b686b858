"""Issue 17's budget decision from probe results (adadex.analysis.budget), on fixture result folders."""

from __future__ import annotations

import json
from pathlib import Path

import pandas as pd

from adadex.analysis import budget as b


def _probe(root: Path, env: str, test: list[tuple[int, float]], train_success_from: int | None, seed: int = 0) -> None:
    d = root / "ours" / env / f"seed_{seed}"
    d.mkdir(parents=True)
    tc = [{"step": s, "test_success_rate": v, "test_episodes": 2, "test_steps": 160} for s, v in test]
    (d / "metrics.json").write_text(json.dumps({"status": "ok", "env": env, "seed": seed, "total_steps": test[-1][0],
                                                "test_curve": tc, "git_commit": "abc1234def", "reference_hash": "h"}))
    steps = list(range(256, test[-1][0] + 1, 25_600))
    succ = [0.0 if train_success_from is None or s < train_success_from else 0.5 for s in steps]
    pd.DataFrame({"step": steps, "success_rate": succ}).to_csv(d / "curve.csv", index=False)


def _curve(values: dict[int, float], last: int = 1_000_192) -> list[tuple[int, float]]:
    """Checkpoint tests every 25,088 steps up to `last`; success v from each key step on."""
    out, v = [], 0.0
    for s in [*range(25_088, last, 25_088), last]:
        for k, val in values.items():
            if s >= k:
                v = val
        out.append((s, v))
    return out


def test_the_smallest_passing_candidate_is_chosen(tmp_path):
    _probe(tmp_path, "mustard_pose1", _curve({300_000: 1.0}), 50_000)
    _probe(tmp_path, "cracker_pose2", _curve({400_000: 0.5}), 60_000)
    _probe(tmp_path, "sugar_pose1", _curve({}), None)
    probes = b.read_probe(tmp_path)
    d = b.decide(probes)
    assert d.budget == 500_000 and d.passing[250_000] == [] and d.passing[500_000] == ["cracker_pose2", "mustard_pose1"]
    p = {x.env: x for x in probes}
    assert p["mustard_pose1"].tested_step[250_000] == 250_880 and p["mustard_pose1"].first_test_pass_step == 301_056
    assert p["sugar_pose1"].first_train_success_step is None and p["cracker_pose2"].first_train_success_step == 77_056


def test_fallback_blocked_and_undecided(tmp_path):
    a, c, u = tmp_path / "a", tmp_path / "c", tmp_path / "u"
    _probe(a, "mustard_pose1", _curve({300_000: 1.0}), 50_000)  # one env passing is not enough
    _probe(a, "cracker_pose2", _curve({}), None)
    assert b.decide(b.read_probe(a)).budget == b.FALLBACK
    for env in ("mustard_pose1", "cracker_pose2"):
        _probe(c, env, _curve({}), None)
    d = b.decide(b.read_probe(c))
    assert d.budget is None and d.reason.startswith("blocked")
    _probe(u, "mustard_pose1", _curve({}, last=600_064), 50_000)  # stopped early: not yet decidable
    d = b.decide(b.read_probe(u))
    assert d.budget is None and d.reason.startswith("undecided") and not d.complete
    # every finished run fails, but an env of the probe sweep has not finished: the fallback waits for it
    d = b.decide(b.read_probe(a), expected_envs=["mustard_pose1", "cracker_pose2", "sugar_pose1"])
    assert d.budget is None and not d.complete and d.reason.endswith("not finished: sugar_pose1")


def test_cli_writes_the_decision_and_refuses_a_run_without_test_curve(tmp_path, capsys):
    _probe(tmp_path / "r", "mustard_pose1", _curve({100_000: 1.0}), 20_000)
    _probe(tmp_path / "r", "cracker_pose2", _curve({200_000: 0.5}), 20_000)
    assert b.main(["--results", str(tmp_path / "r"), "--out", str(tmp_path / "o")]) == 0
    assert "budget=cpu_repro: 250,000 steps" in capsys.readouterr().out
    dec = json.loads((tmp_path / "o" / "budget_decision.json").read_text())
    assert dec["budget"] == 250_000 and (tmp_path / "o" / "budget_probe.png").stat().st_size > 0
    m = tmp_path / "r" / "ours" / "mustard_pose1" / "seed_0" / "metrics.json"
    m.write_text(json.dumps({**json.loads(m.read_text()), "test_curve": []}))
    assert b.main(["--results", str(tmp_path / "r")]) == 2
    err = capsys.readouterr().err
    assert "no test_curve" in err and "\n" == err[-1] and err.count("\n") == 1


def test_no_runs_is_one_line(tmp_path, capsys):
    assert b.main(["--results", str(tmp_path)]) == 2
    assert "no finished probe runs" in capsys.readouterr().err


def test_candidates_are_ruled_out_early_and_runs_in_progress_count(tmp_path, capsys):
    """A candidate at which too few envs can still pass is ruled out before the probe ends; once all are, the
    fallback is certain. Runs in progress are read from their checkpoints (--runs)."""
    import torch

    envs = ["mustard_pose1", "cracker_pose2", "sugar_pose1"]
    _probe(tmp_path / "r", "mustard_pose1", _curve({}), 50_000)  # finished, fails everywhere
    ck = tmp_path / "runs" / "ours" / "cracker_pose2" / "seed_0" / "cpu_1m-abc" / "checkpoint.pt"
    ck.parent.mkdir(parents=True)
    tc = [{"step": s, "test_success_rate": v} for s, v in _curve({275_000: 1.0, 300_000: 0.0}, last=525_000)]
    torch.save({"global_step": 525_000, "test_curve": tc, "curve": [{"step": 256, "success_rate": 0.0},
                                                                  {"step": 173_056, "success_rate": 0.25}]}, ck)
    probes = b.read_probe(tmp_path / "r") + b.read_partial(tmp_path / "runs", finished=b.read_probe(tmp_path / "r"))
    part = probes[-1]
    assert part.partial and part.total_steps == 525_000 and part.first_train_success_step == 173_056
    assert part.test_at[250_000] == 0.0 and part.test_at[500_000] == 0.0 and part.test_at[1_000_000] is None
    d = b.decide(probes, expected_envs=envs)  # sugar has not started: 1M could still pass (cracker + sugar)
    assert d.budget is None and d.ruled_out == [250_000, 500_000] and "ruled out: 250k, 500k" in d.reason
    # the same, but cracker failed at 1M too: nothing can pass any more -> the fallback, decided early
    tc_all = [{"step": s, "test_success_rate": 0.0} for s in range(25_000, 1_000_001, 25_000)]
    torch.save({"global_step": 1_000_000, "test_curve": tc_all, "curve": []}, ck)
    d = b.decide(b.read_probe(tmp_path / "r") + b.read_partial(tmp_path / "runs"), expected_envs=envs)
    assert d.budget == b.FALLBACK and not d.complete and d.reason.startswith("every candidate is ruled out")
    # a smaller candidate that could still pass keeps a larger passing one from being chosen
    early = [b._probe_of("a", 0, 1_000_000, [{"step": 250_000, "test_success_rate": 1.0},
                                             {"step": 500_000, "test_success_rate": 1.0}], 10),
             b._probe_of("b", 0, 1_000_000, [{"step": 250_000, "test_success_rate": 0.0},
                                             {"step": 500_000, "test_success_rate": 1.0}], 10)]
    assert b.decide(early, expected_envs=["a", "b", "c"]).budget is None  # c may pass at 250k
    assert b.decide(early, expected_envs=["a", "b"]).budget == 500_000
    assert b.main(["--results", str(tmp_path / "r"), "--runs", str(tmp_path / "runs"), "--out", str(tmp_path / "o")]) == 0
    assert "(running)" in capsys.readouterr().out and (tmp_path / "o" / "budget_probe.png").stat().st_size > 0
    assert b.main(["--results", str(tmp_path / "r"), "--runs", str(tmp_path / "nowhere")]) == 2
    err = capsys.readouterr().err
    assert "no such runs directory" in err and err.count("\n") == 1
