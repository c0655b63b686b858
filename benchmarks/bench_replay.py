"""Open-loop replay of each task's reference: how often does it alone lift the object >= 0.20 m?

One JSON line per task and sigma: {"bench": "replay", "env", "sigma", "episodes", "success_rate",
"mean_max_lift", "mean_pregrasp_tip_err"}. The reference's actuated joints are followed through the
delta-action interface (clipped per step), spread over the horizon minus a 10-step hold.
"""

from __future__ import annotations

import argparse
import json

import numpy as np


def main() -> None:
    from adadex.envs import TASKS, make_env
    from adadex.envs.replay import replay_reference
    from adadex.retarget import load_reference

    ap = argparse.ArgumentParser()
    ap.add_argument("--tasks", nargs="*", default=list(TASKS))
    ap.add_argument("--episodes", type=int, default=20)
    ap.add_argument("--sigmas", nargs="*", type=float, default=[0.0, 1.0])
    ap.add_argument("--horizon", type=int, default=80)
    ap.add_argument("--build", action="store_true", help="build missing references (else report them missing)")
    args = ap.parse_args()
    from adadex.retarget.build import reference_path

    for task in args.tasks:
        if not args.build and not reference_path(task).exists():
            print(json.dumps({"bench": "replay", "env": task, "error": f"reference not shipped: {reference_path(task)}"}), flush=True)
            continue
        try:
            ref = load_reference(task)
        except Exception as e:
            print(json.dumps({"bench": "replay", "env": task, "error": f"{type(e).__name__}: {e}"}), flush=True)
            continue
        env = make_env(task, reference=ref, horizon=args.horizon)
        for sigma in args.sigmas:
            env.unwrapped.set_pose_noise(sigma)
            res = []
            for ep in range(args.episodes):
                env.reset(seed=1000 + ep)
                r = replay_reference(env, ref, args.horizon)
                res.append((r.success, r.max_lift, r.pregrasp_tip_err))
            s, lift, err = (np.array(x, dtype=float) for x in zip(*res))
            print(json.dumps({
                "bench": "replay", "env": task, "sigma": sigma, "episodes": args.episodes,
                "success_rate": round(float(s.mean()), 3), "mean_max_lift": round(float(lift.mean()), 4),
                "mean_pregrasp_tip_err": round(float(np.nanmean(err)), 4),
            }), flush=True)
        env.close()


if __name__ == "__main__":
    main()
