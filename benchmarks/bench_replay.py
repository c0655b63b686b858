"""Is a reference usable? Open-loop replay of each task's reference through the delta-action interface.

    make bench BENCH=replay                       # every env, sigma 0 and 1
    python benchmarks/bench_replay.py --tasks sugar_pose2 --sigmas 0 --episodes 1

One JSON line per env and sigma (names are a contract, DESIGN.md section 2; other tools read them):
  within_eps_frac          steps whose fingertips (object frame) lie within eps of the scheduled frame
  demo_progress            the trajectory-following reward's best matched frame / (frames - 1), as training logs it
  action_noise             Gaussian noise on every command, in action bounds (--action-noise; 0 = the plain replay)
  reference_version        "v3 (refined)" (adadex.algos.refine) or "v2 (kinematic)"
  pregrasp_tip_err_sum_mm  summed 5-fingertip position error at the step scheduled at the pre-grasp frame
  closure_tip_err_sum_mm   the same at the end of the closure (fingers on the object)
  (*_per_finger_mm)        the same errors as a per-finger mean
  max_consecutive_dist     max distance between consecutive reference frames (trajectory-following units)
  max_delta_over_bound     max over joints and control steps of |reference change per step| / action bound
  contact_gate_steps       steps where the thumb and >= 2 other fingers touch (the contact reward's gate)
  max_lift_m, success      object lift and success (lift >= 0.20 m) of the replay
  tf_return                trajectory-following reward summed over the replay (paper constants)
Episode values are means over --episodes (success and within_eps_frac as rates); reference-only values are
exact. The replay leads the reference by `lead_steps` control steps (the PD drives' lag, see
adadex.envs.agent.pd_lead_steps); --lead 0 replays without the lead.
"""

from __future__ import annotations

import argparse
import json
import sys

import numpy as np


def reference_checks(ref, horizon: int, control_freq: int, eps_cfg) -> dict:
    """Reference-only usability numbers: max consecutive-frame distance, max per-step change over the bound."""
    import torch

    from adadex.envs.agent import ARM_DELTA, HAND_DELTA
    from adadex.envs.registry import reference_schedule
    from adadex.rewards.trajectory_following import trajectory_dist
    from adadex.robot import actuated_from_reference

    tips = torch.as_tensor(ref.fingertip_rel_obj, dtype=torch.float64)
    consec = [float(trajectory_dist(tips[k : k + 1], tips[k + 1 : k + 2], eps_cfg.a1, eps_cfg.a2)[0, 0])
              for k in range(ref.num_frames - 1)]
    sched = reference_schedule(ref, horizon, control_freq=control_freq)
    q = actuated_from_reference(ref.qpos)[np.concatenate([[0], sched])]
    bound = np.array([ARM_DELTA] * 7 + [HAND_DELTA] * 6)
    ratio = np.abs(np.diff(q, axis=0)) / bound
    return {
        "max_consecutive_dist": round(max(consec) if consec else 0.0, 4),
        "max_delta_over_bound": round(float(ratio.max()), 3),
        "max_delta_over_bound_arm": round(float(ratio[:, :7].max()), 3),
        "max_delta_over_bound_hand": round(float(ratio[:, 7:].max()), 3),
    }


def closure_index(ref) -> int:
    """Reference frame at the end of the finger closure (new references store it; older ones: the demo's)."""
    if "closure_index" in ref.provenance:
        return int(ref.provenance["closure_index"])
    demo = ref.provenance.get("demo_provenance", {})
    return int(demo.get("grasp_frame", ref.pregrasp_index))


def episode_metrics(trace, ref, cfg) -> dict:
    import torch

    from adadex.rewards.trajectory_following import TrajectoryFollowing, trajectory_dist

    ref_tips = torch.as_tensor(ref.fingertip_rel_obj, dtype=torch.float64)
    tips = torch.as_tensor(trace.tips, dtype=torch.float64)
    d_sched = trajectory_dist(tips, ref_tips, cfg.a1, cfg.a2)[torch.arange(len(tips)), torch.as_tensor(trace.frames)]
    tf = TrajectoryFollowing(ref_tips, 1, cfg.a1, cfg.a2, cfg.eta, cfg.b, cfg.eps)
    ret = sum(float(tf.compute(tips[t : t + 1])["reward"][0]) for t in range(len(tips)))

    def err_at(frame: int) -> tuple[float, float]:
        at = np.nonzero(trace.frames >= frame)[0]
        if not at.size:
            return float("nan"), float("nan")
        e = np.linalg.norm(trace.tips[at[0], :, :3] - ref.fingertip_rel_obj[frame, :, :3], axis=-1) * 1e3
        return float(e.sum()), float(e.mean())

    pre, pre_f = err_at(ref.pregrasp_index)
    clo, clo_f = err_at(closure_index(ref))
    return {
        "within_eps_frac": float((d_sched < cfg.eps).double().mean()),
        "demo_progress": float(tf.demo_progress()[0]),
        "pregrasp_tip_err_sum_mm": pre, "pregrasp_tip_err_per_finger_mm": pre_f,
        "closure_tip_err_sum_mm": clo, "closure_tip_err_per_finger_mm": clo_f,
        "contact_gate_steps": int(trace.contact_gate(cfg.contact_min_other).sum()),
        "max_fingers_touching": int(trace.contacts.sum(axis=1).max()) if len(trace.contacts) else 0,
        "max_lift_m": trace.max_lift, "success": float(trace.success.any()), "tf_return": ret,
        "steps": len(trace.frames),
    }


def main(argv: list[str] | None = None) -> int:
    from adadex.envs import ENV_TASKS, TASKS, make_env
    from adadex.envs.agent import pd_lead_steps
    from adadex.envs.replay import replay_trace
    from adadex.provenance import git_commit, machine
    from adadex.retarget import load_reference
    from adadex.retarget.build import reference_path
    from adadex.rewards import RewardConfig

    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--tasks", nargs="*", default=list(ENV_TASKS), help=f"any of {', '.join(TASKS)}")
    ap.add_argument("--episodes", type=int, default=5, help="replays per env and sigma (seeds 1000, 1001, ...)")
    ap.add_argument("--sigmas", nargs="*", type=float, default=[0.0, 1.0])
    ap.add_argument("--horizon", type=int, default=80)
    ap.add_argument("--control-freq", type=int, default=20)
    ap.add_argument("--lead", type=int, default=None, help="control steps the replay leads the reference (default: PD lag)")
    ap.add_argument("--action-noise", nargs="*", type=float, default=[0.0],
                    help="Gaussian noise on every replay command, in action bounds (std); one line per value")
    ap.add_argument("--build", action="store_true", help="build missing references (else report them missing)")
    args = ap.parse_args(argv)
    bad = [t for t in args.tasks if t not in TASKS]
    if bad:
        print(f"error: unknown task {bad[0]!r}; known: {', '.join(TASKS)}", file=sys.stderr)
        return 2
    if args.episodes < 1 or any(not 0.0 <= s <= 1.0 for s in args.sigmas):
        print("error: --episodes must be >= 1 and every --sigmas value in [0, 1]", file=sys.stderr)
        return 2
    cfg = RewardConfig()
    commit = git_commit()
    mach = machine()
    lead = pd_lead_steps(args.control_freq) if args.lead is None else args.lead
    command = "python benchmarks/bench_replay.py " + " ".join(argv if argv is not None else sys.argv[1:])
    for task in args.tasks:
        if not args.build and not reference_path(task).exists():
            print(json.dumps({"bench": "replay", "env": task, "error": f"reference not shipped: {reference_path(task)}"}), flush=True)
            continue
        ref = load_reference(task)
        checks = reference_checks(ref, args.horizon, args.control_freq, cfg)
        env = make_env(task, reference=ref, horizon=args.horizon, control_freq=args.control_freq)
        version = "v3 (refined)" if "refined" in ref.provenance else "v2 (kinematic)"
        for sigma, noise in [(s, n) for s in args.sigmas for n in args.action_noise]:
            env.unwrapped.set_pose_noise(sigma)
            eps_ = []
            for ep in range(args.episodes):
                env.reset(seed=1000 + ep)
                rng = np.random.default_rng(1000 + ep)
                eps_.append(episode_metrics(replay_trace(env, ref, args.horizon, lead, action_noise=noise, rng=rng), ref, cfg))
            mean = {k: float(np.nanmean([e[k] for e in eps_])) for k in eps_[0]}
            line = {
                "bench": "replay", "env": task, "sigma": sigma, "action_noise": noise, "episodes": args.episodes,
                "lead_steps": lead, "reference_version": version,
                "within_eps_frac": round(mean["within_eps_frac"], 3), "demo_progress": round(mean["demo_progress"], 3),
                "pregrasp_tip_err_sum_mm": round(mean["pregrasp_tip_err_sum_mm"], 1),
                "pregrasp_tip_err_per_finger_mm": round(mean["pregrasp_tip_err_per_finger_mm"], 1),
                "closure_tip_err_sum_mm": round(mean["closure_tip_err_sum_mm"], 1),
                "closure_tip_err_per_finger_mm": round(mean["closure_tip_err_per_finger_mm"], 1),
                **checks,
                "contact_gate_steps": round(mean["contact_gate_steps"], 1),
                "max_fingers_touching": int(max(e["max_fingers_touching"] for e in eps_)),
                "max_lift_m": round(mean["max_lift_m"], 4),
                "success": round(mean["success"], 3),
                "tf_return": round(mean["tf_return"], 2),
                "reference_frames": ref.num_frames,
                "reference_hash": ref.content_hash(),
                "git_commit": commit,
                "command": command,
                "machine": mach,
            }
            print(json.dumps(line), flush=True)
        env.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
