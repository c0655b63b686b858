"""`make matrix`'s front end: the plan printed, or run for a sitting (adadex.matrix: the whole story)."""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

from adadex.config import ConfigError
from adadex.matrix.plan import DEFAULT_TABLES, MatrixError, build_plan, format_plan, parse_list
from adadex.matrix.run import run_plan
from adadex.provenance import REPO_ROOT, dirty_tree_refusal, git_commit


def _positive(name: str, text: str, kind: type) -> float | int:
    try:
        v = kind(text)
    except (TypeError, ValueError):
        raise MatrixError(f"{name} must be a positive {'whole ' if kind is int else ''}number, got {text!r}") from None
    if not (v > 0 and math.isfinite(v)):
        raise MatrixError(f"{name} must be a positive {'whole ' if kind is int else ''}number, got {text!r}")
    return v


def main(argv: list[str] | None = None, out=None) -> int:
    out = out or sys.stdout
    p = argparse.ArgumentParser(prog="make matrix", description=__doc__.split("\n\n")[0])
    p.add_argument("--budget", default="cpu")
    p.add_argument("--hours", default="2", help="wall-clock hours for this sitting (project default 2)")
    p.add_argument("--tables", default=",".join(DEFAULT_TABLES))
    p.add_argument("--jobs", default="2")
    p.add_argument("--envs", default="")
    p.add_argument("--exps", default="")
    p.add_argument("--seeds", default="")
    p.add_argument("--plan", action="store_true", help="print the plan only")
    p.add_argument("--results", default=None, help="results folder (default: the tables' results/)")
    p.add_argument("--runs-dir", default=None, help="checkpoints, logs and measured paces (default: runs/)")
    a = p.parse_args(argv)
    t0 = time.time()
    try:
        hours = float(_positive("HOURS", a.hours, float))
        jobs = int(_positive("JOBS", a.jobs, int))
        tables = parse_list(a.tables)
        if not a.plan:
            results = Path(a.results) if a.results else REPO_ROOT / "results"
            commit = git_commit()
            if dirty_tree_refusal(str(results), False, commit):
                raise MatrixError(f"the working tree has uncommitted changes (commit {commit}): results need provenance; "
                                  "commit first (or run from a clean `git worktree`), then make matrix")
        plan = build_plan(tables, a.budget, a.results, a.runs_dir, parse_list(a.envs), parse_list(a.exps),
                          parse_list(a.seeds))
    except (MatrixError, ConfigError) as e:
        print(f"make matrix: {e}", file=sys.stderr)
        return 2
    for line in format_plan(plan, jobs, cells=a.plan):
        print(line, file=out)
    if a.plan:
        return 0
    if not plan.todo:
        print("[matrix] nothing to run: every cell is present", file=out)
        return 0
    print(f"[matrix] running up to {jobs} at a time for {hours:g} h", file=out, flush=True)
    return run_plan(plan, hours, jobs, clock_start=t0, out=out)
