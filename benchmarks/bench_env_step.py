"""Env overhead: the same scene and actions through env.step and through bare scene.step() calls.

Prints one JSON line: {"bench": "env_step", "env", "steps_per_s", "physics_only_steps_per_s", "ratio", ...}.
ratio = physics-only time / env.step time (best of --rounds alternating rounds each); --fast 0 measures
the plain ManiSkill path (ManiSkill controller + BaseEnv.step + struct wrappers).
Uses a synthetic in-sim reference so it runs without shipped references.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

import numpy as np
import torch


def _reference(task: str):
    try:
        from adadex.retarget import load_reference

        return load_reference(task), "shipped"
    except Exception:
        sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
        from envs_common import fk_reference

        return fk_reference(task, task.split("_")[0]), "synthetic_fk"


def physics_only_seconds(base, actions) -> float:
    """The actions into the controller (`agent.set_action`) and bare PhysX sub-steps of the unwrapped env `base`,
    nothing else of an env step: the yardstick of this bench and of bench_train's `ratio_physics`."""
    substeps = base.sim_freq // base.control_freq
    t0 = time.perf_counter()
    for a in actions:
        base.agent.set_action(a)
        for _ in range(substeps):
            base.scene.step()
    if base.gpu_sim_enabled:
        torch.cuda.synchronize()
    return time.perf_counter() - t0


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--task", default="sugar_pose2")
    ap.add_argument("--steps", type=int, default=400)
    ap.add_argument("--sim-backend", default="cpu")
    ap.add_argument("--num-envs", type=int, default=1)
    ap.add_argument("--rounds", type=int, default=3, help="alternating env / physics rounds; best of each")
    ap.add_argument("--fast", type=int, default=1, help="0: the plain ManiSkill path (fast=False)")
    args = ap.parse_args()
    from adadex.envs import make_env

    ref, ref_kind = _reference(args.task)
    env = make_env(args.task, num_envs=args.num_envs, sim_backend=args.sim_backend, reference=ref, horizon=args.steps + 1, seed=0,
                   fast=bool(args.fast))
    u = env.unwrapped
    rng = np.random.default_rng(0)
    shape = (args.num_envs, 13)
    acts = [torch.as_tensor(rng.uniform(-1, 1, shape) * env.unwrapped.single_action_space.high, dtype=torch.float32, device=u.device)
            for _ in range(args.steps)]
    substeps = u.sim_freq // u.control_freq

    def run_env() -> float:
        env.reset(seed=0)
        t0 = time.perf_counter()
        for a in acts:
            env.step(a)
        if u.gpu_sim_enabled:
            torch.cuda.synchronize()
        return time.perf_counter() - t0

    def run_physics() -> float:  # the same actions into the same controller, bare PhysX sub-steps
        env.reset(seed=0)
        return physics_only_seconds(u, acts)

    # Alternating rounds, best of each (the CPU is shared: the minimum is the least disturbed run).
    t_env, t_phys = float("inf"), float("inf")
    for _ in range(args.rounds):
        t_env = min(t_env, run_env())
        t_phys = min(t_phys, run_physics())
    n = args.steps * args.num_envs
    print(json.dumps({
        "bench": "env_step", "env": args.task, "sim_backend": args.sim_backend, "num_envs": args.num_envs,
        "control_steps": args.steps, "substeps": substeps, "reference": ref_kind,
        "steps_per_s": round(n / t_env, 1), "physics_only_steps_per_s": round(n / t_phys, 1),
        "ratio": round(t_phys / t_env, 3), "fast": bool(args.fast), "rounds": args.rounds,
        "loadavg_1m": round(os.getloadavg()[0], 2), "cpus": os.cpu_count(),
    }))
    env.close()


if __name__ == "__main__":
    main()
