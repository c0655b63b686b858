"""Open-loop replay of each task's reference: how often does it alone lift the object >= 0.20 m?

One JSON line per task and sigma: {"bench": "replay", "env", "sigma", "episodes", "success_rate",
"mean_max_lift", "mean_pregrasp_tip_err"}. The reference's actuated joints are followed through the
delta-action interface (clipped per step), spread over the horizon minus a 10-step hold.
"""

from __future__ import annotations

import argparse
import json

import numpy as np
import torch


def replay(env, ref, horizon: int) -> tuple[bool, float, float]:
    from adadex.envs import reference_schedule
    from adadex.robot import ACTUATED_JOINTS, REFERENCE_JOINTS

    u = env.unwrapped
    idx = [REFERENCE_JOINTS.index(j) for j in ACTUATED_JOINTS]
    sched = reference_schedule(ref, horizon)
    lo, hi = env.action_space.low, env.action_space.high
    success, max_lift, tip_err = False, 0.0, float("nan")
    for t in range(horizon):
        target = torch.tensor(ref.qpos[sched[t], idx], dtype=torch.float32)
        a = np.clip((target - u.agent.actuated_targets()[0].cpu()).numpy(), lo, hi)
        _, _, term, trunc, info = env.step(a)
        max_lift = max(max_lift, float(info["obj_lift"][0]))
        if sched[t] == ref.pregrasp_index or (np.isnan(tip_err) and sched[t] > ref.pregrasp_index):
            d = info["tip_rel_obj"][0, :, :3].cpu().numpy() - ref.fingertip_rel_obj[ref.pregrasp_index, :, :3]
            tip_err = float(np.linalg.norm(d, axis=-1).mean())
        success = success or bool(info["success"][0])
        if bool(term[0]) or bool(trunc[0]):
            break
    return success, max_lift, tip_err


def main() -> None:
    from adadex.envs import TASKS, make_env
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
                res.append(replay(env, ref, args.horizon))
            s, lift, err = (np.array(x, dtype=float) for x in zip(*res))
            print(json.dumps({
                "bench": "replay", "env": task, "sigma": sigma, "episodes": args.episodes,
                "success_rate": round(float(s.mean()), 3), "mean_max_lift": round(float(lift.mean()), 4),
                "mean_pregrasp_tip_err": round(float(np.nanmean(err)), 4),
            }), flush=True)
        env.close()


if __name__ == "__main__":
    main()
