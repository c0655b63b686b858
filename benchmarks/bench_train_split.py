"""Where a training frame's time goes (budget=cpu settings, sync collector), measured interleaved.

One process, two copies of the same env setup: per round, 256 env-only steps (random actions through
the adapter, env B), one Collector batch with the policy (env A), the PPO update of that batch, and
256 policy forwards alone. Interleaving at ~1 s granularity lets a drifting machine speed hit every
part alike, which a before/after measurement cannot do (env-only drifts 300-700 frames/s on the VM).

Prints one JSON line {"bench": "train_split", ...}: ms per frame of each part, and the two ratios
they imply: `sync_ratio` = env / (collect + update) (the default collector), `overlap_bound` =
env / max(collect, update) (a perfect overlap on two free cores; an upper bound for algo.collector=async).
    python benchmarks/bench_train_split.py [--rounds 12] [--env sugar_pose2] [--override algo.num_minibatches=4 ...]
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--rounds", type=int, default=12, help="interleaved rounds, one rollout batch each")
    ap.add_argument("--env", default="sugar_pose2")
    ap.add_argument("--override", nargs="*", default=[], help="extra Hydra overrides (what-if runs)")
    args = ap.parse_args()

    import logging

    import torch
    import torchrl  # noqa: F401  (it sets its logger's level on import; ours comes after)
    from hydra import compose, initialize_config_dir

    from adadex.algos.ppo import build_env_factory, build_trainer
    from adadex.config import register_configs
    from adadex.rl.policy import FastCollectPolicy
    from adadex.rl.ppo import seed_everything

    logging.getLogger("torchrl").setLevel(logging.WARNING)
    register_configs()
    overrides = ["+exp=ours", f"env={args.env}", "budget=cpu", "sim=cpu", "algo.collector=sync", *args.override,
                 "sim.num_envs=1"]  # one in-process sub-env: the parts are timed per frame of one env
    with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base="1.3"):
        cfg = compose("config", overrides=overrides)
    torch.set_num_threads(1)
    seed_everything(0)
    make_env = build_env_factory(cfg, seed=0)  # the env run.py trains on (same kwargs)
    env_train, env_only = make_env(), make_env()
    try:
        tr = build_trainer(cfg, env_train, tempfile.mkdtemp(), device="cpu")  # writes nothing (no train(), no save)
        batches = iter(tr._collector())
        policy = FastCollectPolicy(tr.actor)
        F = tr.frames_per_batch
        t = {"env_only": 0.0, "collect": 0.0, "update": 0.0, "policy": 0.0}
        td = env_only.reset()
        tr._update(next(batches))  # warm-up (buffers, first-call costs), not timed
        for _ in range(args.rounds):
            t0 = time.perf_counter()
            for _ in range(F):
                td["action"] = env_only.action_spec.rand()
                _, td = env_only.step_and_maybe_reset(td)
            t1 = time.perf_counter()
            data = next(batches)
            t2 = time.perf_counter()
            tr._update(data)
            t3 = time.perf_counter()
            probe = td.select("observation")
            with torch.no_grad():
                for _ in range(F):
                    policy(probe)
            t4 = time.perf_counter()
            for k, dt in zip(t, (t1 - t0, t2 - t1, t3 - t2, t4 - t3)):
                t[k] += dt
    finally:
        env_train.close()
        env_only.close()
    frames = F * args.rounds
    ms = {k: 1e3 * v / frames for k, v in t.items()}
    print(json.dumps({
        "bench": "train_split", "env": args.env, "frames": frames, "frames_per_batch": F,
        "epochs": int(cfg.algo.epochs), "num_minibatches": int(cfg.algo.num_minibatches),
        "ms_per_frame": {k: round(v, 4) for k, v in ms.items()},
        "collect_overhead_ms": round(ms["collect"] - ms["env_only"], 4),
        "sync_ratio": ms["env_only"] / (ms["collect"] + ms["update"]),
        "collect_ratio": ms["env_only"] / ms["collect"],
        "overlap_bound": ms["env_only"] / max(ms["collect"], ms["update"]),
        "overrides": list(args.override),
    }), flush=True)


if __name__ == "__main__":
    main()
