"""Before / after a refactor: a PPO smoke run, a short edit search, a short edit-policy run and `make tables --quick`
at two commits,
compared field by field (issue 16's regression check). Prints one JSON line per item and a summary line.

    python benchmarks/bench_regression.py [--base aff7357] [--head HEAD] [--env sugar_pose2]

Each commit runs from its own clean `git worktree` (removed afterwards) with this venv's Python. Timing,
provenance and path fields are left out of the comparison (KEYS_IGNORED); everything else must be equal, or the
line lists the fields that differ with both values. A difference is not a failure by itself: the summary line
says which items differ, and the caller explains them (e.g. a deliberate fix between the two commits).
"""

from __future__ import annotations

import argparse
import csv
import json
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
KEYS_IGNORED = {"wall_clock_s", "train_wall_s", "eval_wall_s", "frames_per_s", "env_frames_per_s", "git_commit",
                "machine", "versions", "run_dir", "config_hash", "command", "test_commit", "edited_reference_hash",
                "resumed_from"}
CURVE_IGNORED = {"frames_per_s", "wall_clock_s"}


def _run(cmd: list[str], cwd: Path) -> None:
    import os

    r = subprocess.run(cmd, cwd=cwd, capture_output=True, text=True, env={**os.environ, "PYTHONPATH": str(cwd)})
    if r.returncode != 0:
        tail = (r.stderr or r.stdout).strip().splitlines()[-3:]
        raise RuntimeError(f"{' '.join(cmd[1:4])} at {cwd.name} failed: {' | '.join(tail)}")


def _metrics(path: Path) -> dict:
    return {k: v for k, v in json.loads(path.read_text()).items() if k not in KEYS_IGNORED}


def _curve(path: Path) -> list[dict]:
    with path.open() as f:
        return [{k: v for k, v in row.items() if k not in CURVE_IGNORED} for row in csv.DictReader(f)]


def _diff(a: dict, b: dict) -> dict:
    return {k: [a.get(k), b.get(k)] for k in sorted(set(a) | set(b)) if a.get(k) != b.get(k)}


def produce(rev: str, work: Path, env: str, results: Path) -> Path:
    """Run the four items at `rev`; returns the folder holding their outputs."""
    tree = work / f"tree_{rev}"
    subprocess.run(["git", "worktree", "add", "-f", "--detach", str(tree), rev], cwd=ROOT, check=True, capture_output=True)
    out = work / f"out_{rev}"
    py = sys.executable
    common = [f"env={env}", "seed=0", f"results_dir={out}/results", f"runs_dir={out}/runs", "logger=none", "allow_dirty=true"]
    try:
        _run([py, "run.py", "+exp=ours", "budget=smoke", *common], tree)
        _run([py, "run.py", "+exp=demo_edit_oc", "budget=smoke", "budget.total_steps=1500", "search.population=4",
              "search.elites=2", "search.episodes_per_candidate=1", "search.test_episodes=1", "eval.episodes=2", *common], tree)
        _run([py, "run.py", "+exp=edit_policy", "budget.total_steps=400", "edit_policy.decisions_per_batch=4",
              "edit_policy.minibatch_size=2", "edit_policy.epochs=1", "edit_policy.test_every=1",
              "edit_policy.test_episodes=1", "edit_policy.wide_test_scale=0", "eval.episodes=1", *common], tree)
        _run([py, "-m", "adadex.analysis.tables", "--results", str(results), "--out", str(out / "tables"), "--quick"], tree)
    finally:
        subprocess.run(["git", "worktree", "remove", "--force", str(tree)], cwd=ROOT, capture_output=True)
    return out


def compare(a: Path, b: Path, env: str) -> list[dict]:
    lines = []
    for item, exp in (("ppo_smoke", "ours"), ("edit_search", "demo_edit_oc"), ("edit_policy", "edit_policy")):
        ra, rb = (d / "results" / "single" / exp / env / "seed_0" for d in (a, b))
        dm = _diff(_metrics(ra / "metrics.json"), _metrics(rb / "metrics.json"))
        ca, cb = _curve(ra / "curve.csv"), _curve(rb / "curve.csv")
        rows = [i for i, (x, y) in enumerate(zip(ca, cb)) if x != y] + ([-1] if len(ca) != len(cb) else [])
        lines.append({"bench": "regression", "item": item, "identical": not dm and not rows, "metrics_diff": dm,
                      "curve_rows_differing": rows[:10]})
    ta, tb = a / "tables", b / "tables"
    names = sorted({p.name for p in ta.glob("*.md")} | {p.name for p in tb.glob("*.md")})
    def text(out: Path, name: str) -> str:  # each side's own output folder named alike (the index's command line)
        return (out / "tables" / name).read_text().replace(str(out), "<out>")

    differ = [n for n in names if not ((ta / n).is_file() and (tb / n).is_file()) or text(a, n) != text(b, n)]
    lines.append({"bench": "regression", "item": "make_tables_quick", "identical": not differ, "files_differing": differ,
                  "files": len(names)})
    return lines


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--base", default="HEAD~1", help="the commit before (default HEAD~1; issue 16 used aff7357)")
    ap.add_argument("--head", default="HEAD", help="the commit after (default HEAD)")
    ap.add_argument("--env", default="sugar_pose2")
    ap.add_argument("--results", default=str(ROOT / "results"), help="results root the tables are made from")
    a = ap.parse_args(argv)
    revs = []
    for r in (a.base, a.head):
        p = subprocess.run(["git", "rev-parse", "--short", r], cwd=ROOT, capture_output=True, text=True)
        if p.returncode != 0:
            print(f"error: unknown commit {r!r}", file=sys.stderr)
            return 2
        revs.append(p.stdout.strip())
    work = Path(tempfile.mkdtemp(prefix="adadex_regression_"))
    try:
        outs = [produce(r, work, a.env, Path(a.results)) for r in revs]
        lines = compare(*outs, a.env)
    finally:
        shutil.rmtree(work, ignore_errors=True)
    for ln in lines:
        print(json.dumps({**ln, "base": revs[0], "head": revs[1], "env": a.env}))
    print(json.dumps({"bench": "regression", "item": "summary", "base": revs[0], "head": revs[1],
                      "identical": [ln["item"] for ln in lines if ln["identical"]],
                      "differ": [ln["item"] for ln in lines if not ln["identical"]]}))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
