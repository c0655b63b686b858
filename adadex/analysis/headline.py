"""One line a person reads after `make run`: the run's test result beside the zero-action baseline (same
env, same protocol) and the paper's number for that method and env.

    python -m adadex.analysis.headline --results outputs/make_run/results --exp ours --env sugar_pose2

Reads only result files (metrics.json of the run and of `baseline_zero`) and the paper's CSVs.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from adadex.analysis.paper import ENV_TABLES, env_table


def _metrics(results: Path, exp: str, env: str, sigma: float | None = None) -> dict | None:
    """The newest finished run of exp/env under results (any sweep), tested at `sigma` when given."""
    found = sorted(results.glob(f"*/{exp}/{env}/seed_*/metrics.json"), key=lambda p: p.stat().st_mtime)
    for path in reversed(found):
        m = json.loads(path.read_text())
        if m.get("status") == "ok" and (sigma is None or float(m.get("eval_sigma", m.get("test_sigma", -1))) == sigma):
            return m
    return None


def paper_number(exp: str, env: str) -> float | None:
    """The paper's success rate (percent) for `exp` on `env`, from Table I or II; None if it gives none."""
    for spec in ENV_TABLES:
        value = env_table(spec).get((exp, env))
        if value is not None:
            return float(value)
    return None


def headline(results: Path, exp: str, env: str, paper_exp: str | None = None) -> str:
    """`paper_exp`: the paper's row to print beside the run (default `exp`; e.g. ablation_full, the paper's
    method at the fixed pose, for a run trained and tested there)."""
    run = _metrics(results, exp, env)
    if run is None:
        raise FileNotFoundError(f"no finished {exp} run for {env} under {results}")
    zero = _metrics(results, "baseline_zero", env, float(run.get("eval_sigma", run.get("test_sigma", 1.0))))
    if paper_exp is not None:  # asked for by name: a row the paper does not have is a mistake, not "no number"
        rows = sorted({e for spec in ENV_TABLES for e, _ in env_table(spec)})
        if paper_exp not in rows:
            raise ValueError(f"--paper-exp {paper_exp!r}: the paper's Tables I-II have no such row ({', '.join(rows)})")
    paper_exp = paper_exp or exp
    paper = paper_number(paper_exp, env)

    def fmt(m: dict | None) -> str:
        if m is None:
            return "n/a"
        held, hold = m.get("test_held_rate"), m.get("test_hold_s")
        after = f" (after a {hold:g} s hold)" if isinstance(hold, (int, float)) and hold > 0 else ""
        parts = [f"held {100 * held:.0f} %{after}"] if isinstance(held, (int, float)) else []
        parts.append(f"lifted at some step {100 * m['test_success_rate']:.0f} %")
        for key, name in (("test_demo_progress", "demo progress"), ("test_contact_rate", "contact rate")):
            if isinstance(m.get(key), (int, float)):  # PPO tests; an edit policy's open-loop test has neither
                parts.append(f"{name} {m[key]:.3f}")
        return ", ".join(parts)

    steps = run["total_steps"]
    cases = run.get("test_cases", run["test_episodes"])
    tested = (f"{run['test_episodes']} episodes" if cases == run["test_episodes"] else
              f"{run['test_episodes']} episodes of {cases} deterministic case{'s' if cases != 1 else ''}")
    noise, exact = run.get("test_pose_estimate_noise"), run.get("test_exact_held_rate")
    estimate = (f"\n  the policy read a pose estimate ({noise[0]:g} mm / {noise[1]:g} deg error); with the exact pose: "
                f"held {100 * exact:.0f} %" if isinstance(exact, (int, float)) and noise else "")
    wide = run.get("test_wide_held_rate")
    wide = (f"\n  at {run['test_wide_scale']:g} x the pose range ({run['test_episodes']} more poses): held {100 * wide:.0f} %"
            if isinstance(wide, (int, float)) else "")
    zero_name = ("zero-edit baseline (the reference moved with the object, unedited)"
                 if zero is not None and zero.get("algo") == "edit_policy_baseline" else "zero-action baseline")
    return (f"{exp} on {env} ({run['budget']}: {steps:,} steps, tested at sigma {run.get('eval_sigma', '?')} over "
            f"{tested}): {fmt(run)}{estimate}{wide}\n"
            f"  {zero_name}, same protocol: {fmt(zero)}\n"
            f"  paper ({paper_exp}, {env}, 200M steps on a GPU): "
            + (f"{paper:.2f} % success" if paper is not None else "no number for this cell"))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m adadex.analysis.headline", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--results", type=Path, required=True)
    ap.add_argument("--exp", default="ours")
    ap.add_argument("--env", default="sugar_pose2")
    ap.add_argument("--paper-exp", default=None, help="the paper's row to compare with (default: --exp)")
    args = ap.parse_args(argv)
    try:
        print(headline(args.results, args.exp, args.env, args.paper_exp))
    except (FileNotFoundError, KeyError, ValueError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
