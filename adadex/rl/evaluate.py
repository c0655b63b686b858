"""Test protocol: N episodes at sigma = cfg.eval.sigma (paper: 1), deterministic actions (mean).

success = object lifted >= 0.20 m (the env's `success`). Reported: test_success_rate (success at any
step of the episode, "success_once"), test_held_rate (lifted at the last step of a full-horizon episode:
the env's episodes do not stop at success, env.stop_at_success=False; None where they do; with eval.hold_s > 0
read after that long of the last command, and test_held_at_horizon_rate before it), success_at_end, demo progress (max k_max / (T-1) over the
episode), contact rate (fraction of steps with thumb + >= 2 other fingers on the object), and
test_start_redraws: the test's initial poses drawn again because the object would have started inside the
robot (docs/envs.md; a table tags a sigma > 0 test without this field by its commit), and test_start_violations: those kept and
counted instead, where the env's start check counts (start_check="count", the pre-approach start of
adadex.retarget.preapproach: 0 expected).

At sigma = 0 (the paper's fixed-pose protocol) every episode starts from the same state, and on the CPU
backend with deterministic actions it is the same episode (an episode does not depend on the one before
it): `test_cases` = 1 (distinct initial object poses; else the episode count) and `test_distinct_outcomes`
counts the different (success, return, length) outcomes seen, so a table can say "one deterministic case"
instead of "n episodes".
"""

from __future__ import annotations

import math

import torch
from torchrl.envs import EnvBase
from torchrl.envs.utils import ExplorationType, set_exploration_type

FINAL_PROTOCOL_SEED_BASE = 990_000_000  # eval.pose_split=final: poses no development step used


def protocol_seed(seed: int, split: str = "development") -> int:
    """Seed of the test protocol's episodes for run seed `seed` (the final test, every checkpoint test and
    the baselines: the same initial poses) on the pose split `split` (eval.pose_split)."""
    if split == "final":
        return FINAL_PROTOCOL_SEED_BASE + 1000 * int(seed)
    if split != "development":
        raise ValueError(f"eval.pose_split must be development or final, got {split!r}")
    return int(seed) + 1_000_003


def runs_full_horizon(env: EnvBase) -> bool:
    """Whether the env's episodes run their full horizon (success does not end them: the TorchRL adapter's
    stop_at_success=False), so that success at the last step is the held outcome. A batched wrapper
    (SerialEnv / ParallelEnv) answers for its first sub-env."""
    flag = getattr(env, "stop_at_success", True)
    if isinstance(flag, (list, tuple)):
        flag = flag[0] if flag else True
    return not bool(flag)


def eval_hold_s(eval_cfg, env: EnvBase) -> float:
    """eval.hold_s where the test's episodes run their full horizon (else 0: an episode that stops at success
    has no last command to hold)."""
    return float(eval_cfg.get("hold_s", 0.0) or 0.0) if runs_full_horizon(env) and hasattr(env, "hold_log") else 0.0


STOCHASTIC_KEYS = ("test_success_rate", "test_held_rate", "test_demo_progress", "test_steps")


def stochastic_test(env: EnvBase, actor, eval_cfg, episodes: int, seed: int) -> dict[str, float]:
    """eval.stochastic_at_checkpoints: the sampling policy on the deterministic test's poses (same seed), its
    results as stochastic_<key>; {} when off, or when the test itself samples (eval.deterministic=false)."""
    if not (bool(eval_cfg.get("stochastic_at_checkpoints", False)) and bool(eval_cfg.deterministic)):
        return {}
    res = evaluate(env, actor, episodes, float(eval_cfg.sigma), deterministic=False, seed=seed,
                   hold_s=eval_hold_s(eval_cfg, env))
    return {f"stochastic_{k}": res[k] for k in STOCHASTIC_KEYS}


@torch.no_grad()  # the test builds no autograd graph (and a built-in ManiSkill agent refuses actions that need one)
def evaluate(env: EnvBase, actor, episodes: int, sigma: float, deterministic: bool = True,
             seed: int | None = None, max_steps: int = 10_000, trace: list | None = None,
             hold_s: float = 0.0) -> dict[str, float]:
    """Run the protocol; when `trace` is a list, append the first episode's per-step rows to it
    (step, fingertip_dist_pregrasp, obj_height = lift above the initial pose) for the figure. `hold_s` > 0
    (eval.hold_s): each full-horizon episode goes on that long (control steps at the env's rate) with its last
    command and test_held_rate is read after it (test_held_at_horizon_rate: before)."""
    n = int(torch.Size(env.batch_size).numel())  # [N] or [N, 1] (ParallelEnv of 1-env sims)
    hold_steps = 0
    if float(hold_s or 0.0) > 0:
        if not runs_full_horizon(env) or not hasattr(env, "hold_log"):
            raise ValueError("eval.hold_s > 0 needs full-horizon test episodes of the AdaDex adapter "
                             "(env.stop_at_success=false, one ManiSkillTorchRLEnv): set eval.hold_s=0")
        from adadex.run_config import hold_steps as steps_of

        hold_steps = steps_of(hold_s, env._env.unwrapped.control_freq)
        env.hold_steps, env.hold_log = hold_steps, []
    try:
        res = _evaluate(env, actor, episodes, sigma, deterministic, seed, max_steps, trace, n)
    finally:
        if hold_steps:
            env.hold_steps = 0
    if hold_steps:
        log, env.hold_log = env.hold_log, []
        before = torch.cat([b for b, _ in log])[:episodes] if log else torch.zeros(0)
        res["test_held_at_horizon_rate"] = float(before.mean()) if before.numel() else float("nan")
        res["test_steps"] += len(log) * n * int(hold_steps)
    res["test_hold_s"], res["test_hold_steps"] = (float(hold_s) if hold_steps else 0.0), int(hold_steps)
    return res


def _evaluate(env, actor, episodes, sigma, deterministic, seed, max_steps, trace, n) -> dict[str, float]:
    env.set_pose_noise(float(sigma))
    if seed is not None:
        env.set_seed(int(seed))
    keys = ("ep_success_once", "ep_success_end", "ep_demo_progress", "ep_contact_rate", "ep_return", "ep_len",
            "ep_start_redraws", "ep_start_violations")
    acc: dict[str, list[float]] = {k: [] for k in keys}
    nan_resets = 0
    steps = 0  # simulated steps, every sub-env's, also those of a sub-env whose episode already ended
    rounds = math.ceil(episodes / n)
    etype = ExplorationType.DETERMINISTIC if deterministic else ExplorationType.RANDOM
    with set_exploration_type(etype):
        for r in range(rounds):
            want = min(n, episodes - r * n)
            td = env.reset()
            got = torch.zeros(n, dtype=torch.bool)
            stats = {k: torch.zeros(n) for k in keys}
            for t in range(max_steps):
                td = actor(td)
                out, td = env.step_and_maybe_reset(td)
                steps += n
                done = out["next", "done"].reshape(n).cpu()
                info = out["next", "info"]
                if "nan_reset" in info.keys():
                    nan_resets += int(((info["nan_reset"].reshape(n).cpu() > 0.5) & ~got).sum())
                if trace is not None and r == 0 and not bool(got[0]) and "tip_dist_pregrasp" in info.keys():
                    trace.append({"step": t + 1,
                                  "fingertip_dist_pregrasp": float(info["tip_dist_pregrasp"].reshape(n)[0]),
                                  "obj_height": float(info["obj_lift"].reshape(n)[0])})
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
    held = mean["ep_success_end"] if runs_full_horizon(env) else None
    outcomes = {(s > 0.5, round(float(ret), 6), int(n_steps)) for s, ret, n_steps in
                zip(acc["ep_success_once"], acc["ep_return"], acc["ep_len"])}
    n_eps = len(acc["ep_success_once"])
    return {
        "test_success_rate": mean["ep_success_once"],
        "test_held_rate": held,
        "success_at_end": mean["ep_success_end"],
        "test_demo_progress": mean["ep_demo_progress"],
        "test_contact_rate": mean["ep_contact_rate"],
        "test_return": mean["ep_return"],
        "test_episode_len": mean["ep_len"],
        "test_episodes": n_eps,
        "test_sigma": float(sigma),
        "test_cases": 1 if float(sigma) == 0.0 and n_eps else n_eps,
        "test_distinct_outcomes": len(outcomes),
        "test_nan_resets": nan_resets,
        "test_steps": steps,
        "test_start_redraws": int(round(sum(acc["ep_start_redraws"]))),
        "test_start_violations": int(round(sum(acc["ep_start_violations"]))),
    }
