"""python -m adadex.envs replay TASK [--sigma S] [--episodes N] [--video DIR]"""

from __future__ import annotations

import argparse
import json
import sys


def main(argv: list[str] | None = None) -> int:
    from adadex.envs import TASKS

    ap = argparse.ArgumentParser(prog="python -m adadex.envs")
    sub = ap.add_subparsers(dest="cmd", required=True)
    r = sub.add_parser("replay", help="replay a task's reference open-loop; report lift / pre-grasp error")
    r.add_argument("task", choices=TASKS, metavar="TASK")
    r.add_argument("--sigma", type=float, default=0.0, help="object-pose noise factor in [0, 1]")
    r.add_argument("--episodes", type=int, default=1)
    r.add_argument("--seed", type=int, default=0)
    r.add_argument("--video", default=None, help="folder for an mp4 of the first episode (needs rendering)")
    args = ap.parse_args(argv)
    if not 0.0 <= args.sigma <= 1.0:
        print(f"error: --sigma must be in [0, 1], got {args.sigma}", file=sys.stderr)
        return 2
    from adadex.envs.replay import record_replay, replay_reference
    from adadex.envs.tasks import make_env
    from adadex.retarget import load_reference

    try:
        ref = load_reference(args.task)
        env = make_env(args.task, reference=ref)
        env.unwrapped.set_pose_noise(args.sigma)
        for ep in range(args.episodes):
            env.reset(seed=args.seed + ep)
            res = replay_reference(env, ref, env.unwrapped.horizon)
            print(json.dumps({"task": args.task, "sigma": args.sigma, "seed": args.seed + ep, "success": res.success,
                              "max_lift_m": round(res.max_lift, 4), "pregrasp_tip_err_m": round(res.pregrasp_tip_err, 4)}))
        env.close()
        if args.video:
            print(json.dumps({"video": str(record_replay(args.task, args.video, args.sigma, args.seed))}))
    except (ValueError, RuntimeError, OSError) as e:
        print(f"error: {str(e).splitlines()[0] if str(e) else type(e).__name__}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
