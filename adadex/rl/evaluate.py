"""Test protocol: N episodes at sigma = cfg.eval.sigma (paper: 1), deterministic actions (mean).

success = object lifted >= 0.20 m (the env's `success`). Reported: test_success_rate (success at any
step of the episode, "success_once"), success_at_end, demo progress (max k_max / (T-1) over the
episode), contact rate (fraction of steps with thumb + >= 2 other fingers on the object).
"""

from __future__ import annotations

import math

import torch
from torchrl.envs import EnvBase
from torchrl.envs.utils import ExplorationType, set_exploration_type


@torch.no_grad()
def evaluate(env: EnvBase, actor, episodes: int, sigma: float, deterministic: bool = True,
             seed: int | None = None, max_steps: int = 10_000) -> dict[str, float]:
    n = int(torch.Size(env.batch_size).numel())  # [N] or [N, 1] (ParallelEnv of 1-env sims)
    env.set_pose_noise(float(sigma))
    if seed is not None:
        env.set_seed(int(seed))
    keys = ("ep_success_once", "ep_success_end", "ep_demo_progress", "ep_contact_rate", "ep_return", "ep_len")
    acc: dict[str, list[float]] = {k: [] for k in keys}
    rounds = math.ceil(episodes / n)
    etype = ExplorationType.DETERMINISTIC if deterministic else ExplorationType.RANDOM
    with set_exploration_type(etype):
        for r in range(rounds):
            want = min(n, episodes - r * n)
            td = env.reset()
            got = torch.zeros(n, dtype=torch.bool)
            stats = {k: torch.zeros(n) for k in keys}
            for _ in range(max_steps):
                td = actor(td)
                out, td = env.step_and_maybe_reset(td)
                done = out["next", "done"].reshape(n).cpu()
                first = done & ~got
                if first.any():
                    for k in keys:
                        stats[k][first] = out["next", "info", k].reshape(n).float().cpu()[first]
                    got |= first
                if bool(got.all()):
                    break
            for k in keys:
                acc[k].extend(stats[k][:want].tolist())
    mean = {k: (sum(v) / len(v) if v else float("nan")) for k, v in acc.items()}
    return {
        "test_success_rate": mean["ep_success_once"],
        "success_at_end": mean["ep_success_end"],
        "test_demo_progress": mean["ep_demo_progress"],
        "test_contact_rate": mean["ep_contact_rate"],
        "test_return": mean["ep_return"],
        "test_episode_len": mean["ep_len"],
        "test_episodes": len(acc["ep_success_once"]),
        "test_sigma": float(sigma),
    }
