"""Training throughput vs env-only and physics-only throughput on the same env setup (budget=cpu settings).

Prints one JSON line per collector (algo.collector sync / sync_torchrl / async): {"bench": "train",
"collector", "ratio_physics", "ratio", ...}. Steady-state training frames/s (first logged batch to last:
leaves out the async worker's one-off start-up) over
- `physics_only_frames_per_s`: the untrained policy's actions (what the first batches collect) through
  `agent.set_action` + bare `scene.step()` sub-steps of the same env (as bench_env_step's physics loop):
  `ratio_physics` (issue 30's >= 0.4);
- `env_only_frames_per_s`: the same actions through the same TorchRL adapter: `ratio`.
Both rates are measured before and after the training run in the same process and averaged.
    python benchmarks/bench_train.py [--steps 12800] [--collector sync sync_torchrl async] [--env sugar_pose2]
        [--parallel] [--num-envs 2] [--sim cpu] [--override algo.num_minibatches=4 ...]
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--steps", type=int, default=12800, help="training frames (4 batches of budget=cpu's 3,200)")
    ap.add_argument("--collector", nargs="*", default=["sync", "sync_torchrl"], choices=["sync", "sync_torchrl", "async"],
                    help="algo.collector values to measure, one JSON line each")
    ap.add_argument("--env", default="sugar_pose2")
    ap.add_argument("--sim", default="cpu")
    ap.add_argument("--num-envs", type=int, default=None)
    ap.add_argument("--parallel", action="store_true")
    ap.add_argument("--override", nargs="*", default=[], help="extra Hydra overrides (what-if runs, e.g. algo.num_minibatches=4)")
    args = ap.parse_args()

    import logging

    import torchrl  # noqa: F401  (it sets its logger's level on import; ours comes after)

    from adadex.config import register_configs

    logging.getLogger("torchrl").setLevel(logging.WARNING)  # keep stdout pure JSON lines
    register_configs()
    overrides = ["+exp=ours", f"env={args.env}", "budget=cpu", f"sim={args.sim}", f"budget.total_steps={args.steps}",
                 f"budget.checkpoint_every={10 ** 12}"]
    if args.num_envs:
        overrides.append(f"sim.num_envs={args.num_envs}")
    if args.parallel:
        overrides.append("sim.parallel=true")
    overrides += list(args.override)
    for collector in args.collector:
        print(json.dumps(_bench(args, [*overrides, f"algo.collector={collector}"])), flush=True)


def _policy_actions(trainer, env, steps: int) -> list:
    """Actions of the trainer's untrained policy (its mean plus its exploration noise, what the first batches
    collect) sampled on the reset state; uniform actions over the whole bounds thrash the hand into contacts
    and make the physics itself ~1.5x slower than what training steps."""
    import torch
    from torchrl.envs.utils import ExplorationType, set_exploration_type

    from adadex.rl.policy import FastCollectPolicy

    policy = FastCollectPolicy(trainer.actor)
    td = env.reset()
    with torch.no_grad(), set_exploration_type(ExplorationType.RANDOM):
        return [policy(td.clone())["action"].clone() for _ in range(steps)]


def _env_only_fps(env, actions: list, n: int) -> float:
    """The given actions through the TorchRL adapter (step_and_maybe_reset, as TorchRL's Collector steps it)."""
    td = env.reset()
    t0 = time.time()
    for a in actions:
        td["action"] = a
        _, td = env.step_and_maybe_reset(td)
    return len(actions) * n / (time.time() - t0)


def _physics_only_fps(env, actions: list, n: int) -> float | None:
    """The same actions into the same controller, bare PhysX sub-steps (None: not an in-process adapter)."""
    from bench_env_step import physics_only_seconds

    base = getattr(getattr(env, "_env", None), "unwrapped", None)
    if base is None or not hasattr(base, "scene"):
        return None
    env.reset()
    return len(actions) * n / physics_only_seconds(base, actions)


def _bench(args, overrides: list[str]) -> dict:
    """One side-by-side measurement: env-only frames/s, then a short PPO run, on the same env setup."""
    import torch
    from hydra import compose, initialize_config_dir

    from adadex.algos.ppo import build_env_factory, build_trainer
    from adadex.rl.ppo import seed_everything
    from adadex.run_config import learner_device, num_envs, sim_backend

    with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base="1.3"):
        cfg = compose("config", overrides=overrides)
    device = learner_device(cfg)
    if device == "cpu":
        torch.set_num_threads(1)
    seed_everything(0)
    n = num_envs(cfg)
    make_env = build_env_factory(cfg, seed=0)  # the env run.py trains on (same kwargs)
    env = make_env()
    try:
        # env only and physics only: the untrained policy's actions, before and after the run, so a drifting
        # machine speed averages out
        with tempfile.TemporaryDirectory() as tmp:
            tr = build_trainer(cfg, env, tmp, device=device, env_factory=make_env)  # with the run's curriculum
            acts = _policy_actions(tr, env, args.steps // 4)
            env_before, phys_before = _env_only_fps(env, acts, n), _physics_only_fps(env, acts, n)
            seed_everything(0)
            t1 = time.time()
            res = tr.train(None)
            wall = time.time() - t1
        env_after, phys_after = _env_only_fps(env, acts, n), _physics_only_fps(env, acts, n)
    finally:
        env.close()
    phys_fps = None if phys_before is None else 0.5 * (phys_before + phys_after)
    # steady state: from the first logged batch to the last (leaves out the async worker's start-up,
    # a one-off few seconds; the same formula for both collectors)
    env_fps = 0.5 * (env_before + env_after)
    c0, c1 = res.curve[0], res.curve[-1]
    steady_fps = (c1["step"] - c0["step"]) / max(c1["wall_clock_s"] - c0["wall_clock_s"], 1e-9)
    out = {
        "bench": "train", "actions": "untrained policy", "env": args.env, "sim": sim_backend(cfg), "num_envs": n, "parallel": bool(cfg.sim.parallel),
        "frames": res.total_steps, "frames_per_batch": tr.frames_per_batch,
        "frames_per_s": res.total_steps / wall, "collect_frames_per_s": res.env_frames_per_s,
        "env_only_frames_per_s": env_fps, "env_only_before_after": [env_before, env_after], "ratio_with_startup": (res.total_steps / wall) / env_fps,
        "physics_only_frames_per_s": phys_fps, "physics_only_before_after": [phys_before, phys_after],
        "steady_frames_per_s": steady_fps, "ratio": steady_fps / env_fps,
        "ratio_physics": None if phys_fps is None else steady_fps / phys_fps,
        "torch_threads": torch.get_num_threads(), "loadavg_1m": round(os.getloadavg()[0], 2),
        "epochs": int(cfg.algo.epochs), "num_minibatches": int(cfg.algo.num_minibatches),
        "collector": str(cfg.algo.collector), "overrides": list(args.override),
        "rollout_steps": int(cfg.budget.rollout_steps), "cpus": os.cpu_count(),
    }
    return out


if __name__ == "__main__":
    main()
