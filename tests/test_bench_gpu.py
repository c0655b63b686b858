"""`make bench-gpu`'s learning check (issue 30 item 6) up to the point where CUDA is required: its run.py command
composes and validates, the batch is one episode per sub-env with the CPU update scaled to it, its length fits the
measured pace, and on a machine without CUDA the bench says so in one line (exit 2)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

from hydra import compose

from adadex.run_config import step_plan, validate

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))
import bench_gpu  # noqa: E402


def test_learning_check_command_composes_with_the_cpu_update_scaled_to_the_batch(hydra_ctx):
    steps = bench_gpu.learning_check_steps(40_000.0, 120.0, 1024 * 80, default=0)
    assert steps == 58 * 81_920  # whole batches that fit 120 s at 40k frames/s
    cfg = compose("config", overrides=bench_gpu.learning_check_overrides(1024, steps, "/tmp/gpu_out/results"))
    validate(cfg)
    plan = step_plan(cfg, 1024)
    assert plan.frames_per_batch == 1024 * 80 and plan.total_steps == steps  # one 80-step episode per sub-env
    assert cfg.env.horizon == 80 and not cfg.env.stop_at_success
    a = cfg.algo
    assert (a.gamma, a.lmbda, a.epochs, a.num_minibatches, a.target_kl) == (0.8, 0.9, 8, 8, 0.1)
    assert plan.frames_per_batch // a.num_minibatches == 10_240
    assert (cfg.sim.backend, cfg.curriculum.mode, cfg.eval.sigma, cfg.eval.at_checkpoints) == ("physx_cuda", "fixed", 0.0, True)
    assert cfg.algo.warmstart_episodes == 0 and cfg.exp_name == "ours" and cfg.env.name == "mustard_pose1"
    assert bench_gpu.learning_check_steps(None, 120.0, 81_920, default=7) == 7
    assert bench_gpu.learning_check_steps(10.0, 1.0, 81_920, default=0) == 3 * 81_920  # at least 3 batches


def test_bench_gpu_without_cuda_is_one_line_exit_2():
    import torch

    if torch.cuda.is_available():  # a CUDA machine runs the bench itself (make bench-gpu)
        return
    proc = subprocess.run([sys.executable, str(ROOT / "benchmarks" / "bench_gpu.py"), "--learning-check-s", "60"],
                          capture_output=True, text=True, timeout=120, cwd=ROOT)
    assert proc.returncode == 2 and proc.stdout == ""
    assert proc.stderr.strip().count("\n") == 0 and "CUDA is not available" in proc.stderr
