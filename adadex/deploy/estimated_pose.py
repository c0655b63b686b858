"""The deployment test of a closed-loop policy (a PPO run) under an estimated object pose.

On a real robot the paper's pipeline (adadex.deploy.export) puts the sim object where a pose estimator says it is,
runs the policy for one episode in sim and has the robot track that rollout's joint targets on the real object. An
estimate's error therefore reaches the robot as a rollout planned for the wrong pose, played open loop on the true
one. Per test pose p (the run's own test: its sigma, pose split and protocol seed, so the poses of its final test):
  1. the estimate p^ = p moved by an error (x, y ~ N(0, mm), yaw ~ N(0, deg) about the object's own vertical axis
     through its origin; a function of the protocol seed and the episode's index alone),
  2. the policy's deterministic closed-loop rollout from p^ (the reference moved with p^, as in training), its
     commanded joint targets recorded,
  3. those targets replayed with the object at p, then the test's hold of the last command; held = lifted >= 0.2 m
     after it (and not a failed state).
With no error the same steps give the deployment from an exact pose, and the closed-loop episode itself (the run's
test) is held to the same hold: the three rates side by side say what the open-loop replay and the estimate each
cost. A replay of a rollout's own targets from its own pose reproduces the rollout (tests/test_deploy_estimate.py).

    python -m adadex.deploy.estimated_pose RESULT_DIR [--episodes N] [--noise MM DEG] [--hold-s S] [--runs-dir DIR]

writes RESULT_DIR/deployment_test.json (atomically) beside the run's metrics.json.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import torch

from adadex.geometry import pose_estimate_error, quat_mul_torch

OUT_NAME = "deployment_test.json"
ESTIMATE_STREAM = 0xD3B7  # the estimate's error stream: numpy's rng of [protocol seed, episode index, this]
DEFAULT_NOISE = (5.0, 3.0)  # [ours] mm / deg std, as the edit policy's pose_estimate_noise (config.EditPolicyConf)


def estimate_error(seed: int, index: int, noise: tuple[float, float]) -> tuple[np.ndarray, float]:
    """(dxy [2] m, dyaw rad): the estimate's error of episode `index` of the test with protocol seed `seed`."""
    mm, deg = (float(v) for v in noise)
    return pose_estimate_error([seed, index, ESTIMATE_STREAM], mm / 1000.0, math.radians(deg))


def moved_pose(pose7: torch.Tensor, dxy: np.ndarray, dyaw: float) -> torch.Tensor:
    """`pose7` (pos + quat wxyz) shifted by dxy on the table and turned by dyaw about world z through its origin: the
    height and tilt stay (a turn about the vertical keeps an object's rest height)."""
    out = pose7.clone()
    out[:2] += torch.as_tensor(dxy, dtype=out.dtype)
    h = 0.5 * float(dyaw)
    out[3:] = quat_mul_torch(torch.tensor([math.cos(h), 0.0, 0.0, math.sin(h)], dtype=out.dtype), pose7[3:])
    return out


def draw_test_poses(env: Any, episodes: int, sigma: float, seed: int) -> list[torch.Tensor]:
    """The initial object poses of adadex.rl.evaluate's test with this seed on a one-sub-env env: each of its episodes
    ends in TorchRL's auto-reset (step_and_maybe_reset) and the next round resets again, so its episodes start from
    every other draw of the seeded sequence (tests/test_deploy_estimate.py holds the two equal)."""
    env.set_pose_noise(float(sigma))
    env.set_seed(int(seed))
    poses = []
    for i in range(int(episodes)):
        if i:
            env.reset_tensors()  # the auto-reset at the end of the episode before
        env.reset_tensors()
        poses.append(env._env.unwrapped.obj_init_pose[0].detach().cpu().clone())
    return poses


def _held(info: dict) -> bool:
    ok = torch.as_tensor(info["success"]).reshape(-1)[0] > 0.5
    return bool(ok) and not bool(torch.as_tensor(info["fail"]).reshape(-1)[0])


@torch.no_grad()
def policy_rollout(env: Any, policy: Any, pose7: torch.Tensor, hold_steps: int = 0) -> tuple[torch.Tensor, bool, int]:
    """The deterministic closed-loop episode from `pose7`: (commanded targets [H, 13], held after `hold_steps` of
    the last command (0: lifted at the horizon), simulated control steps)."""
    u = env._env.unwrapped
    obs = env.reset_tensors(obj_pose=pose7)
    targets, steps = [], 0
    while True:
        obs, _r, done, _term, _trunc, _info = env.step_tensors(policy.act(obs).reshape(1, -1))
        targets.append(u.agent.actuated_targets().reshape(-1, 13)[0].detach().cpu().clone())
        steps += 1
        if bool(done.reshape(-1)[0]):
            break
    info = u.hold_last_command(int(hold_steps)) if hold_steps else u.evaluate()
    return torch.stack(targets), _held(info), steps + int(hold_steps)


def replay_targets(env: Any, pose7: torch.Tensor, targets: torch.Tensor, hold_steps: int = 0) -> tuple[bool, int]:
    """`targets` [H, 13] commanded in turn with the object at `pose7` (the robot tracking an exported rollout), then
    the hold: (held, simulated control steps)."""
    u = env._env.unwrapped
    env.reset_tensors(obj_pose=pose7)
    zero = torch.zeros(1, targets.shape[-1])
    for t in range(targets.shape[0]):
        u.set_actuated_targets(targets[t].reshape(1, -1))
        u.step(zero)  # a zero delta: the controller holds the target just set
    info = u.hold_last_command(int(hold_steps)) if hold_steps else u.evaluate()
    return _held(info), int(targets.shape[0]) + int(hold_steps)


def deployment_test(env: Any, policy: Any, episodes: int, sigma: float, seed: int, hold_steps: int,
                    noise: tuple[float, float] = DEFAULT_NOISE, progress: Any = None) -> dict[str, Any]:
    """The test above on a one-sub-env ManiSkillTorchRLEnv of the run's config; rates over `episodes` (>= 1) poses."""
    poses = draw_test_poses(env, episodes, sigma, seed)
    steps = 0  # control steps simulated: two rollouts and two replays per pose, holds included
    closed, exact, estimate, per = [], [], [], []
    for i, p in enumerate(poses):
        tg, held_closed, n = policy_rollout(env, policy, p, hold_steps)
        held_exact, n2 = replay_targets(env, p, tg, hold_steps)
        dxy, dyaw = estimate_error(seed, i, noise)
        p_hat = moved_pose(p, dxy, dyaw)
        tg_hat, _, n3 = policy_rollout(env, policy, p_hat, 0)
        held_est, n4 = replay_targets(env, p, tg_hat, hold_steps)
        steps += n + n2 + n3 + n4
        closed.append(held_closed), exact.append(held_exact), estimate.append(held_est)
        per.append({"pose": [round(float(v), 5) for v in p], "error_xy_mm": [round(float(v) * 1000, 2) for v in dxy],
                    "error_yaw_deg": round(math.degrees(dyaw), 2), "closed_loop_held": held_closed,
                    "exact_replay_held": held_exact, "estimate_replay_held": held_est})
        if progress is not None:
            progress(i + 1, len(poses))
    return {"closed_loop_held_rate": float(np.mean(closed)), "deploy_exact_held_rate": float(np.mean(exact)),
            "deploy_estimate_held_rate": float(np.mean(estimate)), "episodes": len(poses), "sigma": float(sigma),
            "protocol_seed": int(seed), "hold_steps": int(hold_steps), "pose_estimate_noise": [float(v) for v in noise],
            "simulated_steps": int(steps), "per_episode": per}


def checkpoint_of(result_dir: Path, metrics: dict[str, Any], runs_dir: str | Path | None = None) -> Path:
    """The run's final checkpoint: <run_dir>/checkpoint.pt, run_dir as its metrics.json recorded it
    (adadex.provenance.portable_path: in the repo, or in a runs_dir outside it, named by `runs_dir`)."""
    from adadex.provenance import resolve_portable
    from adadex.rl.checkpoint import CKPT_NAME

    run_dir = metrics.get("run_dir")
    if not run_dir:
        raise ValueError(f"{result_dir}/metrics.json names no run_dir: pass --checkpoint")
    return resolve_portable(run_dir, runs_dir) / CKPT_NAME


def run(result_dir: str | Path, episodes: int | None = None, noise: tuple[float, float] = DEFAULT_NOISE,
        checkpoint: str | Path | None = None, hold_s: float | None = None, runs_dir: str | Path | None = None,
        log: Any = print) -> dict[str, Any]:
    """The deployment test of a finished PPO result on its own test's poses and hold (or `hold_s` seconds: a result
    made before the test held has none); writes OUT_NAME beside it."""
    from omegaconf import OmegaConf

    from adadex.io import read_yaml, write_json_atomic
    from adadex.provenance import git_commit, machine, portable_path, repo_relative
    from adadex.rl.evaluate import protocol_seed
    from adadex.rl.inference import load_policy
    from adadex.rl.torchrl_env import env_factory
    from adadex.run_config import hold_steps

    result_dir = Path(result_dir)
    metrics = json.loads((result_dir / "metrics.json").read_text())
    if metrics.get("algo", "ppo") != "ppo" or "test_demo_progress" not in metrics:
        raise ValueError(f"{result_dir}: not a PPO result (the edit policy reads the estimate itself: "
                         "edit_policy.pose_estimate_noise)")
    cfg = OmegaConf.create(read_yaml(result_dir / "config.yaml", ValueError, "run config"))
    ckpt = Path(checkpoint) if checkpoint else checkpoint_of(result_dir, metrics, runs_dir)
    policy = load_policy(ckpt)
    seed = int(metrics["seed"])
    split = metrics.get("test_pose_split", "development")
    n = int(episodes or metrics["test_episodes"])
    sigma = float(metrics.get("test_sigma", cfg.eval.sigma))
    hold_s = float(metrics.get("test_hold_s") or 0.0) if hold_s is None else float(hold_s)
    hold = hold_steps(hold_s, int(cfg.env.control_freq))
    torch.set_num_threads(1)
    t0 = time.time()
    env = env_factory(cfg, seed)()
    try:
        if int(torch.Size(env.batch_size).numel()) != 1:
            raise ValueError(f"{result_dir}: the deployment test runs one sub-env (sim.num_envs=1), the config has "
                             f"{int(torch.Size(env.batch_size).numel())}")
        env.stop_at_success = False  # the episode runs its horizon: the exported trajectory is a whole episode
        policy.check_trained_for(cfg.env.name, int(env.horizon), env._env.unwrapped.reference.content_hash())
        res = deployment_test(env, policy, n, sigma, protocol_seed(seed, split), hold, noise,
                              progress=lambda i, k: log(f"[deploy-test] pose {i}/{k}") if log else None)
    finally:
        env.close()
    out = {"exp": metrics.get("exp"), "env": metrics.get("env"), "seed": seed, "result": repo_relative(result_dir),
           "checkpoint": portable_path(ckpt, runs_dir), "checkpoint_step": policy.global_step, "test_pose_split": split,
           "result_test_held_rate": metrics.get("test_held_rate"), "hold_s": hold_s, **res, "wall_clock_s": round(time.time() - t0, 1),
           "git_commit": git_commit(), "machine": machine(),
           "note": "closed loop = the run's own test episode; deploy = its commanded joint targets replayed open loop "
                   "with the object at the test pose, planned from that pose (exact) or from a pose estimate"}
    write_json_atomic(result_dir / OUT_NAME, out)
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m adadex.deploy.estimated_pose", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("result", type=Path, help="a finished PPO run's result folder (metrics.json, config.yaml)")
    ap.add_argument("--episodes", type=int, default=None, help="test poses (default: the run's test_episodes)")
    ap.add_argument("--noise", type=float, nargs=2, default=list(DEFAULT_NOISE), metavar=("MM", "DEG"),
                    help="the estimate's std: position (mm, each horizontal axis) and yaw (deg); default 5 3")
    ap.add_argument("--checkpoint", default=None, help="the policy (default: the run's final checkpoint)")
    ap.add_argument("--runs-dir", default=None, help="the runs_dir the run's checkpoints lie in, where that is outside "
                    "the repo (its metrics.json records run_dir as <runs_dir>/...)")
    ap.add_argument("--hold-s", type=float, default=None, help="seconds of the last command held after the episode "
                    "(default: the run's own test_hold_s; 0 where it has none)")
    a = ap.parse_args(argv)
    if (a.episodes is not None and a.episodes < 1) or min(a.noise) < 0 or (a.hold_s is not None and a.hold_s < 0):
        print("error: --episodes must be >= 1, --noise values and --hold-s >= 0", file=sys.stderr)
        return 2
    try:
        r = run(a.result, a.episodes, tuple(a.noise), a.checkpoint, a.hold_s, a.runs_dir)
    except (ValueError, FileNotFoundError, KeyError) as e:  # PolicyLoadError is a ValueError
        print(f"error: {str(e).splitlines()[0] if str(e) else type(e).__name__}", file=sys.stderr)
        return 2
    print(f"[deploy-test] {r['exp']}/{r['env']}/seed_{r['seed']}: held closed loop {r['closed_loop_held_rate']:.3f}, "
          f"deployed from the exact pose {r['deploy_exact_held_rate']:.3f}, from a "
          f"{r['pose_estimate_noise'][0]:g} mm / {r['pose_estimate_noise'][1]:g} deg estimate "
          f"{r['deploy_estimate_held_rate']:.3f} ({r['episodes']} poses, {r['simulated_steps']} steps) -> "
          f"{a.result / OUT_NAME}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
