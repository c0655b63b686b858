"""Env overhead: the same scene and actions through env.step and through bare scene.step() calls.

Prints one JSON line: {"bench": "env_step", "env", "steps_per_s", "physics_only_steps_per_s", "ratio", ...}.
Uses a synthetic in-sim reference so it runs without shipped references.
"""

from __future__ import annotations

import argparse
import json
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
        from test_envs_common import fk_reference

        return fk_reference(task, task.split("_")[0]), "synthetic_fk"


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--task", default="sugar_pose2")
    ap.add_argument("--steps", type=int, default=400)
    ap.add_argument("--sim-backend", default="cpu")
    ap.add_argument("--num-envs", type=int, default=1)
    args = ap.parse_args()
    from adadex.envs import make_env

    ref, ref_kind = _reference(args.task)
    env = make_env(args.task, num_envs=args.num_envs, sim_backend=args.sim_backend, reference=ref, horizon=args.steps + 1, seed=0)
    u = env.unwrapped
    rng = np.random.default_rng(0)
    shape = (args.num_envs, 13)
    acts = [torch.as_tensor(rng.uniform(-1, 1, shape) * env.unwrapped.single_action_space.high, dtype=torch.float32, device=u.device)
            for _ in range(args.steps)]
    substeps = u.sim_freq // u.control_freq

    env.reset(seed=0)
    t0 = time.perf_counter()
    for a in acts:
        env.step(a)
    t_env = time.perf_counter() - t0

    env.reset(seed=0)
    t0 = time.perf_counter()
    for a in acts:
        u.agent.set_action(a)
        for _ in range(substeps):
            u.scene.step()
    if u.gpu_sim_enabled:
        torch.cuda.synchronize()
    t_phys = time.perf_counter() - t0
    n = args.steps * args.num_envs
    print(json.dumps({
        "bench": "env_step", "env": args.task, "sim_backend": args.sim_backend, "num_envs": args.num_envs,
        "control_steps": args.steps, "substeps": substeps, "reference": ref_kind,
        "steps_per_s": round(n / t_env, 1), "physics_only_steps_per_s": round(n / t_phys, 1),
        "ratio": round(t_phys / t_env, 3),
    }))
    env.close()


if __name__ == "__main__":
    main()
