"""GPU benchmark (`make bench-gpu`): physx_cuda with 1024 and 4096 sub-envs of sugar_pose2.

JSON lines (a "bench": "gpu" key each):
  {"part": "device", "device": <name>, ...}
  {"part": "env", "num_envs": N, "frames_per_s", "peak_torch_mem_gib", "gpu_mem_used_gib", ...}   random actions
  {"part": "ppo", "num_envs": N, "frames_per_s", "iterations", ...} or {"part": "ppo", "skipped": reason}
  {"part": "learning_check", "num_envs": 1024, "total_steps", "test_held_rate", ...}   with --learning-check-s > 0:
      `ours` from scratch at the fixed pose (budget=gpu_learning_check), as many whole batches as the measured PPO
      pace fits in the time; its results entry under --out/results (issue 30 item 6)
Each part runs in its own subprocess (one PhysX GPU context per process) under a shared deadline
(`--budget-s`, default 450 s, < 8 min in all). Without CUDA it prints one line to stderr and exits 2.

    python benchmarks/bench_gpu.py [--num-envs 1024 4096] [--steps 200] [--ppo-iters 3] [--budget-s 450]
        [--learning-check-s 240 --out gpu_out]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
TASK = "sugar_pose2"


def _emit(d: dict) -> None:
    print(json.dumps({"bench": "gpu", **d}), flush=True)


def _reference():
    try:
        from adadex.retarget import load_reference

        return load_reference(TASK), "shipped"
    except Exception:  # noqa: BLE001
        sys.path.insert(0, str(ROOT / "tests"))
        from envs_common import fk_reference

        return fk_reference(TASK, "sugar"), "synthetic_fk"


def worker_env(n: int, steps: int) -> None:
    """Env-only throughput: random actions, `steps` control steps after 10 warm-up steps."""
    import torch

    from adadex.envs import make_env

    ref, kind = _reference()
    t0 = time.perf_counter()
    env = make_env(TASK, num_envs=n, sim_backend="gpu", reference=ref, horizon=10 ** 6, seed=0)
    build_s = time.perf_counter() - t0
    u = env.unwrapped
    hi = torch.as_tensor(u.single_action_space.high, device=u.device)
    env.reset(seed=0)
    for _ in range(10):
        env.step((torch.rand(n, 13, device=u.device) * 2 - 1) * hi)
    torch.cuda.synchronize()
    t0 = time.perf_counter()
    for _ in range(steps):
        obs, *_ = env.step((torch.rand(n, 13, device=u.device) * 2 - 1) * hi)
    torch.cuda.synchronize()
    dt = time.perf_counter() - t0
    finite = bool(torch.isfinite(obs).all())
    free, total = torch.cuda.mem_get_info()
    _emit({
        "part": "env", "env": TASK, "num_envs": n, "control_steps": steps, "substeps": u.sim_freq // u.control_freq,
        "frames_per_s": round(n * steps / dt, 1), "build_s": round(build_s, 1), "obs_finite": finite, "reference": kind,
        "peak_torch_mem_gib": round(torch.cuda.max_memory_allocated() / 2 ** 30, 3),
        "gpu_mem_used_gib": round((total - free) / 2 ** 30, 3),  # PhysX's own buffers are not torch allocations
    })
    env.close()


def worker_ppo(n: int, iters: int) -> None:
    """End-to-end PPO (adadex.rl.ppo.PPOTrainer, exp=ours, budget=paper rollout length) for `iters` iterations."""
    try:
        import tempfile

        import torch
        from hydra import compose, initialize_config_dir
        from omegaconf import OmegaConf

        from adadex.algos.ppo import build_env_factory, build_trainer
        from adadex.config import register_configs
        from adadex.rl.ppo import seed_everything
    except Exception as e:  # noqa: BLE001  (the trainer is not there yet)
        _emit({"part": "ppo", "num_envs": n, "skipped": f"adadex.rl trainer not importable: {type(e).__name__}: {e}"})
        return
    register_configs()
    overrides = ["+exp=ours", f"env={TASK}", "budget=paper", "sim=gpu", f"sim.num_envs={n}", f"budget.checkpoint_every={10 ** 12}"]
    with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base="1.3"):
        cfg = compose("config", overrides=overrides)
    rollout = int(cfg.budget.rollout_steps)
    cfg = OmegaConf.merge(cfg, {"budget": {"total_steps": iters * rollout * n}})
    seed_everything(0)
    env = build_env_factory(cfg, seed=0)()  # the env run.py trains on (one batched GPU sim)
    try:
        with tempfile.TemporaryDirectory() as tmp:
            tr = build_trainer(cfg, env, tmp)  # learner_device(cfg), config_hash(cfg), the run's curriculum
            t0 = time.perf_counter()
            res = tr.train(None)
            torch.cuda.synchronize()
            wall = time.perf_counter() - t0
    finally:
        env.close()
    _emit({
        "part": "ppo", "env": TASK, "num_envs": n, "iterations": tr.iterations, "frames": res.total_steps,
        "frames_per_batch": tr.frames_per_batch, "frames_per_s": round(res.total_steps / wall, 1),
        "collect_frames_per_s": getattr(res, "env_frames_per_s", None), "wall_s": round(wall, 1),
        "peak_torch_mem_gib": round(torch.cuda.max_memory_allocated() / 2 ** 30, 3),
    })


LC_TASK = "mustard_pose1"  # the learning check's env (issue 29's first learning-check env)


def learning_check_overrides(num_envs: int, total_steps: int, results_dir: str) -> list[str]:
    """run.py overrides of the GPU learning check: `ours` from scratch at the fixed pose, tested at every
    checkpoint (budget=gpu_learning_check: one episode per sub-env per batch, the CPU update scaled to it)."""
    return ["+exp=ours", f"env={LC_TASK}", "curriculum=fixed", "eval.sigma=0", "sim=gpu", f"sim.num_envs={num_envs}",
            "budget=gpu_learning_check", f"budget.total_steps={total_steps}", f"results_dir={results_dir}",
            "sweep_name=gpu_learning_check"]


def learning_check_steps(ppo_frames_per_s: float | None, seconds: float, batch: int, default: int) -> int:
    """Whole batches that fit `seconds` of training at the measured PPO pace (at least 3; `default` unmeasured)."""
    if not ppo_frames_per_s:
        return default
    return max(3, int(ppo_frames_per_s * seconds // batch)) * batch


def run_learning_check(num_envs: int, seconds_left: float, ppo_fps: float | None, out_dir: Path) -> dict:
    """python run.py <learning_check_overrides> within `seconds_left`; its metrics.json's test results."""
    batch = num_envs * 80
    train_s = max(30.0, 0.6 * (seconds_left - 60))  # start-up (imports, GPU build) and the checkpoint tests aside
    steps = learning_check_steps(ppo_fps, train_s, batch, default=10 * batch)
    results = out_dir / "results"
    cmd = [sys.executable, str(ROOT / "run.py"), *learning_check_overrides(num_envs, steps, str(results))]
    t0 = time.monotonic()
    try:
        proc = subprocess.run(cmd, cwd=ROOT, timeout=seconds_left, capture_output=True, text=True,
                              env=dict(os.environ, PYTHONPATH=str(ROOT)))
    except subprocess.TimeoutExpired:
        return {"part": "learning_check", "num_envs": num_envs, "total_steps": steps,
                "skipped": f"timed out after {seconds_left:.0f} s"}
    wall = time.monotonic() - t0
    found = sorted(results.glob(f"gpu_learning_check/ours/{LC_TASK}/seed_0/metrics.json"))
    if not found:
        err = (proc.stderr.strip().splitlines() or proc.stdout.strip().splitlines() or ["no output"])[-1]
        return {"part": "learning_check", "num_envs": num_envs, "total_steps": steps, "error": f"exit {proc.returncode}: {err[:300]}"}
    m = json.loads(found[0].read_text())
    keep = ("status", "total_steps", "train_wall_s", "frames_per_s", "test_success_rate", "test_held_rate",
            "test_demo_progress", "test_contact_rate", "stochastic_test_held_rate", "stochastic_test_demo_progress")
    return {"part": "learning_check", "env": LC_TASK, "num_envs": num_envs, "wall_s": round(wall, 1),
            "command": "python run.py " + " ".join(learning_check_overrides(num_envs, steps, "$OUT/results")),
            "metrics": str(found[0].relative_to(out_dir)), **{k: m.get(k) for k in keep},
            "test_curve": m.get("test_curve")}


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--num-envs", type=int, nargs="+", default=[1024, 4096])
    ap.add_argument("--steps", type=int, default=200, help="timed control steps for the env-only part")
    ap.add_argument("--ppo-iters", type=int, default=3)
    ap.add_argument("--budget-s", type=float, default=450.0, help="deadline for all parts together")
    ap.add_argument("--learning-check-s", type=float, default=0.0,
                    help="seconds for the GPU learning check after the other parts (0: not run); 1024 sub-envs")
    ap.add_argument("--out", default=os.environ.get("OUT", "gpu_out"), help="the learning check's results go under it")
    ap.add_argument("--worker", choices=["env", "ppo"], help=argparse.SUPPRESS)
    args = ap.parse_args()

    import torch

    if not torch.cuda.is_available():
        print("bench_gpu: CUDA is not available (torch.cuda.is_available() is False); run `make bench-gpu` on a CUDA machine",
              file=sys.stderr)
        return 2
    if args.worker == "env":
        worker_env(args.num_envs[0], args.steps)
        return 0
    if args.worker == "ppo":
        worker_ppo(args.num_envs[0], args.ppo_iters)
        return 0

    import mani_skill
    import sapien

    _emit({"part": "device", "device": torch.cuda.get_device_name(0), "torch": torch.__version__,
           "cuda": torch.version.cuda, "mani_skill": mani_skill.__version__, "sapien": sapien.__version__})
    deadline = time.monotonic() + args.budget_s
    rc = 0
    ppo_fps: dict[int, float] = {}
    for part in ("env", "ppo"):
        for n in args.num_envs:
            left = deadline - time.monotonic()
            if left < 30:
                _emit({"part": part, "num_envs": n, "skipped": f"deadline: {args.budget_s:.0f} s budget spent"})
                continue
            cmd = [sys.executable, __file__, "--worker", part, "--num-envs", str(n), "--steps", str(args.steps),
                   "--ppo-iters", str(args.ppo_iters)]
            try:
                proc = subprocess.run(cmd, cwd=ROOT, timeout=left, capture_output=True, text=True,
                                      env=dict(os.environ, PYTHONPATH=str(ROOT)))
            except subprocess.TimeoutExpired:
                _emit({"part": part, "num_envs": n, "skipped": f"timed out after {left:.0f} s"})
                rc = 1
                continue
            lines = [ln for ln in proc.stdout.splitlines() if ln.startswith("{")]
            for ln in lines:
                print(ln, flush=True)
                d = json.loads(ln)
                if d.get("part") == "ppo" and d.get("frames_per_s"):
                    ppo_fps[n] = float(d["frames_per_s"])
            if proc.returncode != 0 or not lines:
                err = (proc.stderr.strip().splitlines() or ["no output"])[-1]
                _emit({"part": part, "num_envs": n, "error": f"exit {proc.returncode}: {err[:300]}"})
                rc = 1
    if args.learning_check_s > 0:
        n = 1024
        line = run_learning_check(n, args.learning_check_s, ppo_fps.get(n), Path(args.out))
        _emit(line)
        rc = rc or (0 if "status" in line else 1)
    return rc


if __name__ == "__main__":
    sys.exit(main())
