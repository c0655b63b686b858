"""The CPU budget decision, read from the budget probe's results (`+sweep=cpu_repro_budget`).

`budget=cpu_repro` is the smallest candidate step count at which the paper's method reaches the pass rate of
fixed-pose test success on enough of the learning-check envs. Each probe run trains once to the largest
candidate and is tested at every checkpoint (`eval.at_checkpoints`, metrics.json `test_curve`); with a constant
learning rate and no curriculum a run's policy at step s is the final policy of a run with budget s, so one run
answers every candidate. The test at a candidate is the first checkpoint test at or after it.

    python -m adadex.analysis.budget --results results/cpu_repro_budget [--out results/cpu_repro_budget]
        [--runs runs/cpu_repro_budget]

Prints the decision and a per-env table; with --out also writes budget_decision.json, budget_probe.md and
budget_probe.png there. With --runs, runs still in progress count too, read from their last checkpoint
(`partial`): a candidate is ruled out as soon as too few envs can still pass there, so the rule can be
decided before every run has reached the largest candidate.
"""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import asdict, dataclass, field
from pathlib import Path

import pandas as pd

from adadex.analysis.run_curves import load_curve

CANDIDATES = (250_000, 500_000, 1_000_000)
PASS_RATE = 0.5  # fixed-pose test success a candidate needs on an env
ENVS_NEEDED = 2  # of the probe's envs
FALLBACK = 500_000  # the budget when no candidate passes but some training success exists
SWEEP = "cpu_repro_budget"  # the probe's sweep preset (conf/sweep/); its env list is the set that must finish


@dataclass
class EnvProbe:
    env: str
    seed: int
    total_steps: int
    first_train_success_step: int | None  # first curve row with a training success (None: none)
    test_at: dict[int, float | None]  # candidate -> test success there (None: the run did not get that far)
    tested_step: dict[int, int | None]  # candidate -> step of the checkpoint test used
    first_test_pass_step: int | None  # first checkpoint test >= PASS_RATE
    git_commit: str = ""
    reference_hash: str = ""
    partial: bool = False  # read from a run in progress (its last checkpoint), not from finished results
    test_steps: list[int] = field(default_factory=list)  # every checkpoint test (for the figure)
    test_values: list[float] = field(default_factory=list)


@dataclass
class Decision:
    budget: int | None  # None: blocked (no training success anywhere)
    reason: str
    passing: dict[int, list[str]] = field(default_factory=dict)  # candidate -> envs that pass there
    complete: bool = True  # every run reached the largest candidate
    ruled_out: list[int] = field(default_factory=list)  # candidates that too few envs can still pass

    def to_dict(self) -> dict:
        return {**asdict(self), "passing": {str(k): v for k, v in self.passing.items()}}


def _first_success_step(run_dir: Path) -> int | None:
    c = load_curve(run_dir)
    if c is None or "success_rate" not in c.columns:
        return None
    hit = c[c["success_rate"] > 0]
    return int(hit["step"].iloc[0]) if len(hit) else None


def _probe_of(env: str, seed: int, total_steps: int, test_curve: list[dict], first_success: int | None,
              **extra) -> EnvProbe:
    tc = sorted(test_curve, key=lambda r: r["step"])
    test_at, tested_step = {}, {}
    for c in CANDIDATES:
        row = next((r for r in tc if r["step"] >= c), None)
        test_at[c] = None if row is None else float(row["test_success_rate"])
        tested_step[c] = None if row is None else int(row["step"])
    passed = next((int(r["step"]) for r in tc if float(r["test_success_rate"]) >= PASS_RATE), None)
    return EnvProbe(env=env, seed=seed, total_steps=total_steps, first_train_success_step=first_success,
                    test_at=test_at, tested_step=tested_step, first_test_pass_step=passed,
                    test_steps=[int(r["step"]) for r in tc], test_values=[float(r["test_success_rate"]) for r in tc],
                    **extra)


def read_probe(results: Path, exp: str = "ours") -> list[EnvProbe]:
    """One EnvProbe per finished run of `exp` under `results` (<exp>/<env>/seed_<k>/metrics.json)."""
    out = []
    for path in sorted(Path(results).glob(f"{exp}/*/seed_*/metrics.json")):
        m = json.loads(path.read_text())
        if m.get("status", "ok") != "ok":
            continue
        if not m.get("test_curve"):
            raise ValueError(f"{path}: no test_curve (the probe needs eval.at_checkpoints=true)")
        out.append(_probe_of(str(m["env"]), int(m["seed"]), int(m["total_steps"]), m["test_curve"],
                             _first_success_step(path.parent), git_commit=str(m.get("git_commit", "")),
                             reference_hash=str(m.get("reference_hash", ""))))
    return out


def read_partial(runs: Path, exp: str = "ours", finished: list[EnvProbe] | None = None) -> list[EnvProbe]:
    """Runs of `exp` still in progress under a runs dir (<exp>/<env>/seed_<k>/<budget>-<hash>/checkpoint.pt),
    read from the checkpoint's test and training curves; (env, seed) pairs in `finished` are skipped."""
    import torch

    done = {(p.env, p.seed) for p in finished or []}
    out = []
    for ck in sorted(Path(runs).glob(f"{exp}/*/seed_*/*/checkpoint.pt")):
        env, seed = ck.parents[2].name, int(ck.parents[1].name.removeprefix("seed_"))
        if (env, seed) in done:
            continue
        st = torch.load(ck, map_location="cpu", weights_only=False)
        if not st.get("test_curve"):
            raise ValueError(f"{ck}: no test_curve (the probe needs eval.at_checkpoints=true)")
        hit = [int(r["step"]) for r in st.get("curve") or [] if float(r.get("success_rate", 0.0)) > 0]
        out.append(_probe_of(env, seed, int(st["global_step"]), st["test_curve"], hit[0] if hit else None,
                             partial=True))
        done.add((env, seed))
    return out


def decide(probes: list[EnvProbe], expected_envs: list[str] | None = None) -> Decision:
    """The rule: the smallest candidate with >= ENVS_NEEDED envs at >= PASS_RATE; none by the largest:
    FALLBACK, said so; no training success on any env by the largest: blocked (budget None). With
    `expected_envs` (the probe sweep's envs), a run not finished yet keeps the fallback and the block undecided,
    unless every candidate is already ruled out (too few envs can still pass at it) and a training success
    exists: then the fallback is certain."""
    if not probes:
        raise ValueError("no finished probe runs")
    envs = sorted(set(expected_envs or []) | {p.env for p in probes})
    missing = sorted(set(expected_envs or []) - {p.env for p in probes})
    complete = all(p.test_at[CANDIDATES[-1]] is not None for p in probes) and not missing
    passing = {c: sorted(p.env for p in probes if (p.test_at[c] or 0.0) >= PASS_RATE) for c in CANDIDATES}
    failed = {c: {p.env for p in probes if p.test_at[c] is not None and p.test_at[c] < PASS_RATE} for c in CANDIDATES}
    if expected_envs:  # the probe's env set is known: count the envs that can still pass at c
        ruled_out = [c for c in CANDIDATES if len(envs) - len(failed[c]) < ENVS_NEEDED]
    else:  # only what was seen: c is out once every run was tested there
        ruled_out = [c for c in CANDIDATES if all(p.test_at[c] is not None for p in probes)
                     and len(passing[c]) < ENVS_NEEDED]
    for c in CANDIDATES:
        if len(passing[c]) >= ENVS_NEEDED:
            return Decision(c, f"{len(passing[c])} of {len(probes)} envs reach >= {PASS_RATE:.0%} fixed-pose test "
                               f"success by {c:,} steps ({', '.join(passing[c])})", passing, complete, ruled_out)
        if c not in ruled_out:
            break  # a smaller candidate may still pass: a larger one cannot be chosen yet
    trained = any(p.first_train_success_step is not None for p in probes)
    if not complete and len(ruled_out) == len(CANDIDATES) and trained:
        return Decision(FALLBACK, f"every candidate is ruled out before the probe finished (fewer than {ENVS_NEEDED} "
                                  f"of {len(envs)} envs can still pass at each); the issue's fallback {FALLBACK:,} "
                                  "(training successes exist)", passing, complete, ruled_out)
    if not complete:
        unfinished = f"; not finished: {', '.join(missing)}" if missing else ""
        out = f"; ruled out: {', '.join(f'{c // 1000}k' for c in ruled_out)}" if ruled_out else ""
        return Decision(None, "undecided: no candidate passes yet and not every run has reached "
                              f"{CANDIDATES[-1]:,} steps (resume the sweep){out}{unfinished}", passing, complete, ruled_out)
    if not trained:
        return Decision(None, f"blocked: no training success on any env by {CANDIDATES[-1]:,} steps", passing, complete,
                        ruled_out)
    return Decision(FALLBACK, f"no candidate passes by {CANDIDATES[-1]:,} steps; the issue's fallback "
                              f"{FALLBACK:,} (training successes exist, tests stay below {PASS_RATE:.0%})", passing, complete,
                    ruled_out)


def table(probes: list[EnvProbe]) -> str:
    def pct(v):
        return "-" if v is None else f"{100 * v:.0f} %"

    head = "| env | seed | steps run | first training success | " + " | ".join(f"test at {c // 1000}k" for c in CANDIDATES) + \
        " | first test >= 50 % | commit |"
    lines = [head, "|" + "---|" * (6 + len(CANDIDATES))]
    for p in probes:
        lines.append(f"| {p.env} | {p.seed} | {p.total_steps:,}{' (running)' if p.partial else ''} | "
                     f"{'-' if p.first_train_success_step is None else f'{p.first_train_success_step:,}'} | "
                     + " | ".join(pct(p.test_at[c]) for c in CANDIDATES)
                     + f" | {'-' if p.first_test_pass_step is None else f'{p.first_test_pass_step:,}'} | {p.git_commit[:7]} |")
    return "\n".join(lines)


def figure(results: Path, probes: list[EnvProbe], path: Path, exp: str = "ours") -> None:
    """Fixed-pose test success at every checkpoint and the training success curve, one panel per env."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(probes), figsize=(4.2 * len(probes), 3.3), squeeze=False)
    for ax, p in zip(axes[0], probes):
        c = None if p.partial else load_curve(Path(results) / exp / p.env / f"seed_{p.seed}")
        if c is not None:
            roll = c["success_rate"].rolling(20, min_periods=1).mean()
            ax.plot(c["step"] / 1e3, 100 * roll, color="0.6", lw=1, label="training episodes (20-batch mean)")
        ax.plot(pd.Series(p.test_steps) / 1e3, 100 * pd.Series(p.test_values), "o-", ms=3, color="C0",
                label="fixed-pose test")
        for c in CANDIDATES:
            ax.axvline(c / 1e3, color="C3", ls=":", lw=1)
        ax.axhline(100 * PASS_RATE, color="C3", lw=0.8, alpha=0.5)
        ax.set_title(f"{p.env}, seed {p.seed}" + (f" (running, {p.total_steps:,} steps)" if p.partial else ""), fontsize=9)
        ax.set_xlabel("environment steps (thousands)")
        ax.set_ylim(-3, 103)
        ax.grid(alpha=0.3)
    axes[0][0].set_ylabel("success (%)")
    axes[0][0].legend(fontsize=7, loc="upper left")
    fig.suptitle(f"Budget probe ({exp}, fixed pose): dotted = candidates {', '.join(f'{c // 1000}k' for c in CANDIDATES)}, "
                 f"line = {PASS_RATE:.0%}", fontsize=9)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    from adadex.io import write_json_atomic, write_text_atomic

    ap = argparse.ArgumentParser(prog="python -m adadex.analysis.budget", description=__doc__.splitlines()[0])
    ap.add_argument("--results", type=Path, default=Path("results/cpu_repro_budget"))
    ap.add_argument("--exp", default="ours")
    ap.add_argument("--out", type=Path, default=None, help="write budget_decision.json, budget_probe.md/.png here")
    ap.add_argument("--runs", type=Path, default=None,
                    help="also read runs in progress from their checkpoints under this runs dir (e.g. runs/cpu_repro_budget)")
    ap.add_argument("--sweep", default=SWEEP, help=f"the probe's sweep preset, whose envs must all finish (default {SWEEP})")
    a = ap.parse_args(argv)
    from adadex.analysis.grid import sweep_definition
    from adadex.analysis.paper import REPO_ROOT

    expected = sweep_definition(a.sweep, [REPO_ROOT / "conf" / "sweep"]).get("env") or None
    try:
        probes = read_probe(a.results, a.exp)
        if a.runs is not None:
            if not a.runs.is_dir():
                raise ValueError(f"--runs {a.runs}: no such runs directory")
            probes += read_partial(a.runs, a.exp, probes)
        decision = decide(probes, expected)
    except ValueError as e:
        print(f"budget: {e} (under {a.results})", file=sys.stderr)
        return 2
    text = table(probes)
    verdict = ("budget=cpu_repro: " + (f"{decision.budget:,} steps" if decision.budget else "none") + f" - {decision.reason}")
    print(text + "\n\n" + verdict)
    if a.out is not None:
        write_json_atomic(a.out / "budget_decision.json", {
            **decision.to_dict(), "probes": [asdict(p) for p in probes], "candidates": list(CANDIDATES),
            "pass_rate": PASS_RATE, "envs_needed": ENVS_NEEDED, "expected_envs": expected})
        write_text_atomic(a.out / "budget_probe.md", f"{text}\n\n{verdict}\n")
        figure(a.results, probes, a.out / "budget_probe.png", a.exp)
    return 0


if __name__ == "__main__":
    sys.exit(main())
