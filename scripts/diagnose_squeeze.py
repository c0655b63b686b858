"""Diagnosis for the beyond-the-paper work: does a finger squeeze alone (no hand offset) make the open-loop
replay of each shipped reference lift its object? One JSON line per (task, squeeze) at sigma = 0.

    python scripts/diagnose_squeeze.py [--episodes 3] [--out results/beyond/diagnosis/squeeze_only.jsonl]
"""

from __future__ import annotations

import argparse
import json

import numpy as np


def main() -> None:
    from adadex.envs import TASKS, EnvSpec
    from adadex.envs.replay import replay_reference
    from adadex.io import write_jsonl_atomic
    from adadex.retarget import load_reference
    from adadex.retarget.edit import ReferenceEdit, edit_reference
    from adadex.retarget.edit_search import search_env

    ap = argparse.ArgumentParser()
    ap.add_argument("--tasks", nargs="*", default=[t for t in TASKS if t.split("_")[-1] in ("pose1", "pose2")])
    ap.add_argument("--squeeze", nargs="*", type=float, default=[0.0, 0.4, 0.8, 1.2])
    ap.add_argument("--episodes", type=int, default=3)
    ap.add_argument("--out", default="results/beyond/diagnosis/squeeze_only.jsonl")
    a = ap.parse_args()
    lines = []
    for task in a.tasks:
        ref = load_reference(task)
        env = search_env(EnvSpec(task), 0)
        for sq in a.squeeze:
            edited = edit_reference(ref, ReferenceEdit(squeeze=sq))
            res = []
            for ep in range(a.episodes):
                env.reset(seed=2000 + ep)
                res.append(replay_reference(env, edited, 80))
            line = {"diagnosis": "squeeze_only", "env": task, "squeeze_rad": sq, "sigma": 0.0, "episodes": a.episodes,
                    "success_rate": float(np.mean([r.success for r in res])),
                    "mean_max_lift_m": round(float(np.mean([r.max_lift for r in res])), 4)}
            print(json.dumps(line), flush=True)
            lines.append(line)
        env.close()
    write_jsonl_atomic(a.out, lines)


if __name__ == "__main__":
    main()
