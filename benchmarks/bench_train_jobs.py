"""Two training jobs at once vs one (issue 30 item 2: a sweep with n_jobs=2 should use both cores).

Runs benchmarks/bench_train.py (sync collector, budget=cpu settings) alone, then two copies at the same time, and
prints one JSON line: {"bench": "train_jobs", "one_job_frames_per_s", "two_jobs_frames_per_s": [a, b],
"speedup": (a + b) / one, "loadavg_1m_before", ...}. On a loaded box the speedup says little: the line records the
load average before each phase so a reader can tell.
    python benchmarks/bench_train_jobs.py [--steps 12800] [--env sugar_pose2]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent


def _launch(args) -> subprocess.Popen:
    cmd = [sys.executable, str(HERE / "bench_train.py"), "--collector", "sync", "--steps", str(args.steps), "--env", args.env]
    return subprocess.Popen(cmd, cwd=HERE.parent, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)


def _fps(proc: subprocess.Popen) -> float:
    out, _ = proc.communicate()
    lines = [json.loads(ln) for ln in out.splitlines() if ln.startswith("{")]
    if proc.returncode != 0 or not lines:
        raise SystemExit(f"bench_train_jobs: bench_train.py failed (exit {proc.returncode})")
    return float(lines[-1]["steady_frames_per_s"])


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--steps", type=int, default=12800)
    ap.add_argument("--env", default="sugar_pose2")
    args = ap.parse_args()
    load_one = os.getloadavg()[0]
    one = _fps(_launch(args))
    load_two = os.getloadavg()[0]
    pair = [_launch(args), _launch(args)]
    two = [_fps(p) for p in pair]
    print(json.dumps({
        "bench": "train_jobs", "env": args.env, "steps": args.steps, "one_job_frames_per_s": round(one, 1),
        "two_jobs_frames_per_s": [round(x, 1) for x in two], "speedup": round(sum(two) / one, 3),
        "loadavg_1m_before": [round(load_one, 2), round(load_two, 2)], "cpus": os.cpu_count(),
    }))
    return 0


if __name__ == "__main__":
    sys.exit(main())
