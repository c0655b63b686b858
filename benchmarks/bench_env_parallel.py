"""Env-only CPU throughput with 1 and with 2 worker processes (each its own 1-sub-env CPU env).

Prints one JSON line: {"bench": "env_parallel", "processes": 2, "steps_per_s_1proc", "steps_per_s_2proc",
"speedup", "cpu_share_*", "loadavg_1m_*", ...}. Workers use torch.set_num_threads(1), random actions, and auto-reset
on episode end; both settings are measured in the same run (1 process, then 2, --rounds times, best of each).
"""

from __future__ import annotations

import argparse
import json
import multiprocessing as mp
import os
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _worker(task: str, steps: int, seed: int, ready, go, out) -> None:
    import numpy as np
    import torch

    torch.set_num_threads(1)
    sys.path.insert(0, str(ROOT / "benchmarks"))
    from bench_env_step import _reference

    from adadex.envs import make_env

    ref, _ = _reference(task)
    env = make_env(task, reference=ref, seed=seed)
    rng = np.random.default_rng(seed)
    hi = env.unwrapped.single_action_space.high
    acts = [torch.as_tensor(rng.uniform(-1, 1, (1, 13)) * hi, dtype=torch.float32) for _ in range(steps)]
    env.reset(seed=seed)
    for a in acts[:20]:  # warm-up
        env.step(a)
    ready.set()
    go.wait()
    t0, c0 = time.perf_counter(), time.process_time()
    for a in acts:
        _, _, term, trunc, _ = env.step(a)
        if bool(term[0] or trunc[0]):
            env.reset()
    out.put((time.perf_counter() - t0, time.process_time() - c0))
    env.close()


def measure(ctx, task: str, procs: int, steps: int) -> tuple[float, float]:
    """(aggregate control steps/s, mean CPU share = CPU time / wall time per worker) of `procs`
    workers started together (each after its env is built). A share well below 1 means the cores
    were busy with other work."""
    go, out = ctx.Event(), ctx.Queue()
    readies = [ctx.Event() for _ in range(procs)]
    ps = [ctx.Process(target=_worker, args=(task, steps, i, readies[i], go, out)) for i in range(procs)]
    for p in ps:
        p.start()
    for r in readies:
        r.wait()
    go.set()
    res = [out.get() for _ in ps]
    for p in ps:
        p.join()
    return procs * steps / max(w for w, _ in res), sum(c / w for w, c in res) / procs


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--task", default="sugar_pose2")
    ap.add_argument("--steps", type=int, default=800)
    ap.add_argument("--processes", type=int, default=2)
    ap.add_argument("--rounds", type=int, default=2)
    args = ap.parse_args()
    ctx = mp.get_context("spawn")
    load0 = os.getloadavg()
    one, many = (0.0, 0.0), (0.0, 0.0)
    for _ in range(args.rounds):
        one = max(one, measure(ctx, args.task, 1, args.steps))
        many = max(many, measure(ctx, args.task, args.processes, args.steps))
    (one, share1), (many, share_n) = one, many
    load1 = os.getloadavg()
    print(json.dumps({
        "bench": "env_parallel", "env": args.task, "processes": args.processes, "steps_per_worker": args.steps,
        "steps_per_s_1proc": round(one, 1), f"steps_per_s_{args.processes}proc": round(many, 1),
        "speedup": round(many / one, 3), "cpus": os.cpu_count(),
        "cpu_share_1proc": round(share1, 2), f"cpu_share_{args.processes}proc": round(share_n, 2),
        # speedup per unit of CPU actually granted (what free cores would give, if the share were 1)
        "speedup_cpu_normalized": round(many / one * share1 / max(share_n, 1e-9), 3),
        "loadavg_1m_before": round(load0[0], 2), "loadavg_1m_after": round(load1[0], 2),
    }), flush=True)


if __name__ == "__main__":
    main()
