"""Export an unfinished PPO run's progress from its last checkpoint: the training curve, the checkpoint tests and
a progress.json (steps done of planned, config, commit of the run's tree), for committing interim evidence of a
long run that spans sittings (a finished run writes its own results entry instead).

    python scripts/export_run_progress.py <run_dir> --tree <the worktree the run runs from> \
        --out results/diagnosis/<name>/<exp>/<env>/seed_<k>
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("run_dir", type=Path)
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--tree", type=Path, required=True, help="the git worktree the run was started from (its commit)")
    args = ap.parse_args()
    import pandas as pd
    import torch

    from adadex.io import write_text_atomic
    from adadex.rl.checkpoint import CKPT_NAME

    ckpt = args.run_dir / CKPT_NAME
    if not ckpt.is_file():
        print(f"export_run_progress: no {CKPT_NAME} in {args.run_dir}", file=sys.stderr)
        return 2
    state = torch.load(ckpt, map_location="cpu", weights_only=False)
    args.out.mkdir(parents=True, exist_ok=True)
    pd.DataFrame(state["curve"]).to_csv(args.out / "curve.csv", index=False)
    pd.DataFrame(state["test_curve"]).to_csv(args.out / "test_curve.csv", index=False)
    cfg_file = args.run_dir / "config.yaml"
    if cfg_file.is_file():
        write_text_atomic(args.out / "config.yaml", cfg_file.read_text())
    git = ["git", "-C", str(args.tree)]
    sha = subprocess.run([*git, "rev-parse", "HEAD"], capture_output=True, text=True).stdout.strip()
    dirty = subprocess.run([*git, "status", "--porcelain", "--untracked-files=no"], capture_output=True, text=True).stdout.strip()
    if not sha:
        print(f"export_run_progress: {args.tree} is not a git worktree", file=sys.stderr)
        return 2
    tests = state["test_curve"]
    progress = {
        "status": "unfinished", "steps_done": int(state["global_step"]), "steps_planned": int(state["total_steps"]),
        "iterations_done": int(state["iteration"]), "config_hash": state.get("config_hash"),
        "train_wall_s": float(state.get("wall_s", 0.0)), "commit": sha + ("-dirty" if dirty else ""),
        "checkpoint": str(ckpt),
        "last_test": tests[-1] if tests else None,
        "best_test_held_rate": max((t.get("test_held_rate") or 0.0 for t in tests), default=None),
        "best_test_demo_progress": max((t.get("test_demo_progress") or 0.0 for t in tests), default=None),
    }
    write_text_atomic(args.out / "progress.json", json.dumps(progress, indent=2, default=str) + "\n")
    print(json.dumps({k: progress[k] for k in ("steps_done", "steps_planned", "best_test_held_rate",
                                               "best_test_demo_progress")}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
