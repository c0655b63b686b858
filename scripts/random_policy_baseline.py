"""Uniform-random actions in one task: the "random policy" line of the learning sanity check (issue 5).

    python scripts/random_policy_baseline.py sugar_pose2 --episodes 20 --out results/sanity_cpu/random_policy_sugar_pose2.json

Reports, over N episodes at sigma = 0, the same episode statistics the trainer logs: success at any
step, max demo progress (k_max / (T-1) of the trajectory-following reward) and the fraction of steps
with thumb + >= 2 other fingers on the object.
"""

from __future__ import annotations

import argparse
import json
import sys

import numpy as np


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("task")
    ap.add_argument("--episodes", type=int, default=20)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", default=None)
    args = ap.parse_args()

    from adadex.envs import make_env
    from adadex.io import write_json_atomic
    from adadex.rewards import RewardConfig
    from adadex.rl.results import git_commit

    env = make_env(args.task, reward_cfg=RewardConfig(), nan_policy="terminate")
    env.action_space.seed(args.seed)
    succ, prog, contact = [], [], []
    for ep in range(args.episodes):
        env.reset(seed=args.seed + ep)
        s, p, c, n = False, 0.0, 0, 0
        while True:
            _, _, term, trunc, info = env.step(env.action_space.sample())
            s = s or bool(info["success"][0])
            p = max(p, float(info["demo_progress"][0]))
            c += int(info["contacts"][0, 0] and int(info["contacts"][0, 1:].sum()) >= 2)
            n += 1
            if bool(term[0]) or bool(trunc[0]):
                break
        succ.append(s), prog.append(p), contact.append(c / n)
    env.close()
    out = {
        "policy": "uniform random actions", "env": args.task, "episodes": args.episodes, "sigma": 0.0,
        "seed": args.seed, "success_rate": float(np.mean(succ)), "demo_progress": float(np.mean(prog)),
        "contact_rate": float(np.mean(contact)), "git_commit": git_commit(),
    }
    print(json.dumps(out))
    if args.out:
        write_json_atomic(args.out, out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
