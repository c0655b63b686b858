"""Hydra entry point: one run = train (PPO) + evaluate (test protocol) + write results.

    python run.py +exp=ours env=sugar_pose2 seed=0
    python run.py -m +sweep=main_table budget=cpu [hydra/launcher=joblib]

Config errors (unknown key, wrong type, out-of-range value) print one line and exit 2. A failed run
records metrics.json with status "failed" (a previous good result is kept; the failure then goes to
failed.json) and exits 1; inside a multirun the other jobs go on.
"""

from __future__ import annotations

import io
import os
import re
import sys
import time
import traceback
from contextlib import redirect_stderr
from pathlib import Path

import hydra
from omegaconf import DictConfig, OmegaConf

from adadex.config import (
    COMPOSED,
    ConfigError,
    config_hash,
    curriculum_config,
    learner_device,
    num_envs,
    register_configs,
    sim_backend,
    validate,
)

register_configs()

_FAILED_JOBS: list[str] = []
_JOB_STARTED = COMPOSED  # set once Hydra has composed the config (callback) or calls the task function


def _one_line(exc: BaseException) -> str:
    msg = str(exc).strip().splitlines()
    return f"{type(exc).__name__}: {msg[0] if msg else ''}".strip()


def _is_multirun() -> bool:
    try:
        from hydra.core.hydra_config import HydraConfig
        from hydra.types import RunMode

        return HydraConfig.get().mode == RunMode.MULTIRUN
    except Exception:  # noqa: BLE001
        return False


def _env_kwargs(cfg: DictConfig) -> dict:
    kwargs = OmegaConf.to_container(cfg.env.kwargs, resolve=True)
    if not cfg.env.maniskill_id:  # the AdaDex task knows the NaN policy; built-in ManiSkill envs do not
        kwargs.setdefault("nan_policy", cfg.env.nan_policy)
    return kwargs


def run_job(cfg: DictConfig) -> dict:
    """Train + evaluate + write results for one (exp, env, seed). Returns the metrics dict."""
    import torch

    from adadex.curriculum import Curriculum
    from adadex.rl.evaluate import evaluate
    from adadex.rl.logging import RunLogger
    from adadex.rl.ppo import PPOTrainer, seed_everything
    from adadex.rl.results import git_commit, machine, result_dir, versions, write_failure, write_results
    from adadex.rl.torchrl_env import env_factory

    t0 = time.time()
    out_dir = result_dir(cfg.results_dir, cfg.sweep_name, cfg.exp_name, cfg.env.name, cfg.seed)
    run_dir = Path(cfg.run_dir)
    base = {
        "exp": cfg.exp_name, "env": cfg.env.name, "seed": int(cfg.seed), "budget": cfg.budget.name,
        "sweep": cfg.sweep_name, "git_commit": git_commit(), "machine": machine(), "versions": versions(),
    }
    env = None
    try:
        base["config_hash"] = config_hash(cfg)
        validate(cfg)
        backend = sim_backend(cfg)
        device = learner_device(cfg)
        n = num_envs(cfg)
        if device == "cpu":
            torch.set_num_threads(1)
        seed_everything(int(cfg.seed))
        if cfg.algo.name == "edit_search":  # beyond the paper: no PPO, a CEM over one reference edit
            from adadex.rl.edit_search import run_edit_search

            found, rows = run_edit_search(cfg, run_dir, env_kwargs=_env_kwargs(cfg), config_hash=base["config_hash"])
            metrics = {**base, **found}
            write_results(out_dir, metrics, rows)
            (out_dir / "failed.json").unlink(missing_ok=True)
            print(f"[run] {cfg.exp_name}/{cfg.env.name}/seed_{cfg.seed}: test_success_rate={metrics['test_success_rate']:.3f} "
                  f"steps={metrics['total_steps']} first_success={metrics['first_success_step']} -> {out_dir}", flush=True)
            return metrics
        edit_spec = _env_kwargs(cfg).get("reference_edit")
        if edit_spec:  # a searched reference edit: its search steps count toward this variant's budget
            from adadex.retarget.edit import load_edit

            info = load_edit(edit_spec)[1]
            base["pretrain_steps"], base["pretrain_first_success_step"] = info["steps"], info["first_success_step"]
        make_env = env_factory(cfg, int(cfg.seed), env_kwargs=_env_kwargs(cfg))
        env = make_env()
        trainer = PPOTrainer(cfg, env, run_dir, device=device, config_hash=base["config_hash"], env_factory=make_env)
        trainer.curriculum = Curriculum(curriculum_config(cfg), trainer.total_steps)
        trainer.maybe_resume(cfg.resume)
        run_dir.mkdir(parents=True, exist_ok=True)
        OmegaConf.save(cfg, run_dir / "config.yaml", resolve=True)
        logger = RunLogger(run_dir / "tb", tensorboard=cfg.logger.tensorboard, progress_bar=cfg.logger.progress_bar,
                           total=trainer.total_steps, initial=trainer.global_step,
                           desc=f"{cfg.exp_name}/{cfg.env.name}/seed_{cfg.seed}")
        try:
            res = trainer.train(logger)
            t_eval = time.time()
            episodes = cfg.eval.episodes if cfg.eval.episodes is not None else cfg.budget.eval_episodes
            trace: list[dict] = []
            test = evaluate(env, trainer.actor, int(episodes), float(cfg.eval.sigma),
                            deterministic=cfg.eval.deterministic, seed=int(cfg.seed) + 1_000_003, trace=trace)
            eval_s = time.time() - t_eval
            logger.scalars(res.total_steps, {f"test/{k}": v for k, v in test.items()})
        finally:
            logger.close()
        metrics = {
            **base, "status": "ok", "total_steps": res.total_steps, **test,
            "wall_clock_s": res.train_wall_s + eval_s, "train_wall_s": res.train_wall_s, "eval_wall_s": eval_s,
            "frames_per_s": res.frames_per_s, "env_frames_per_s": res.env_frames_per_s,
            "final_sigma": res.sigma, "sigma_full_step": res.sigma_full_step, "iterations": res.iterations,
            "resumed_from": res.resumed_from, "num_envs": n, "sim_backend": backend,
            "reward_kind": cfg.reward.kind, "curriculum_mode": cfg.curriculum.mode,
            "eval_sigma": float(cfg.eval.sigma), "run_dir": str(run_dir),
        }
        write_results(out_dir, metrics, res.curve, trace=trace)
        (out_dir / "failed.json").unlink(missing_ok=True)
        print(f"[run] {cfg.exp_name}/{cfg.env.name}/seed_{cfg.seed}: test_success_rate={metrics['test_success_rate']:.3f} "
              f"steps={res.total_steps} wall={metrics['wall_clock_s']:.1f}s -> {out_dir}", flush=True)
        return metrics
    except Exception as exc:  # noqa: BLE001 - recorded, reported in one line
        line = _one_line(exc)
        if isinstance(exc, ConfigError):
            line = f"config error: {exc}"
            if not _is_multirun():  # a single run with a bad config is no run: nothing goes to results/
                print(line, file=sys.stderr, flush=True)
                sys.exit(2)
        metrics = {**base, "status": "failed", "error": line, "total_steps": 0, "test_success_rate": None,
                   "test_episodes": 0, "wall_clock_s": time.time() - t0}
        metrics.setdefault("config_hash", "unknown")
        try:
            where = write_failure(out_dir, metrics)
        except Exception:  # noqa: BLE001
            where = None
        if os.environ.get("ADADEX_TRACEBACK"):
            traceback.print_exc()
        print(f"[run] FAILED {cfg.exp_name}/{cfg.env.name}/seed_{cfg.seed}: {line} (recorded in {where})",
              file=sys.stderr, flush=True)
        _FAILED_JOBS.append(line)
        if not _is_multirun():
            sys.exit(1)
        return metrics
    finally:
        if env is not None:
            try:
                env.close()
            except Exception:  # noqa: BLE001
                pass


@hydra.main(version_base="1.3", config_path="conf", config_name="config")
def main(cfg: DictConfig) -> None:
    _JOB_STARTED[0] = True
    run_job(cfg)


def _compose_error_line(text: str) -> str:
    """Reduce Hydra's compose/override error report to its one informative line."""
    lines = [ln.strip() for ln in text.splitlines() if ln.strip()]
    lines = [ln for ln in lines if not ln.startswith("Set the environment variable HYDRA_FULL_ERROR")
             and not ln.startswith("Traceback") and not ln.startswith("File ") and not ln.startswith("full_key")
             and not ln.startswith("object_type") and not ln.startswith("reference_type")]
    if not lines:
        return "config error"
    first = re.sub(r"\s+", " ", lines[0])
    if any(ln.startswith("Available options") for ln in lines):  # a missing group option: name them
        start = next(i for i, ln in enumerate(lines) if ln.startswith("Available options")) + 1
        options = []
        for ln in lines[start:]:
            if not re.fullmatch(r"[\w.\-]+", ln):
                break
            options.append(ln)
        return f"config error: {first} (available: {', '.join(options)})"
    detail = next((ln for ln in lines[1:] if ln != first), "")
    return f"config error: {first}" + (f" ({detail})" if detail and len(first) < 60 else "")


def cli() -> int:
    """Run Hydra; a compose-time error (before any job starts) becomes one line and exit code 2."""
    buf = io.StringIO()

    class _Tee(io.TextIOBase):
        """Pass stderr through once a job has started; before that, hold it to condense errors."""

        def write(self, s: str) -> int:  # type: ignore[override]
            if _JOB_STARTED[0]:
                return sys.__stderr__.write(s)
            return buf.write(s)

        def flush(self) -> None:
            sys.__stderr__.flush()

    try:
        with redirect_stderr(_Tee()):
            main()
    except SystemExit as e:
        code = e.code if isinstance(e.code, int) else (0 if e.code is None else 1)
        if code and not _JOB_STARTED[0]:
            print(_compose_error_line(buf.getvalue()), file=sys.stderr)
            return 2
        if buf.getvalue():
            sys.__stderr__.write(buf.getvalue())
        return code
    if buf.getvalue():
        sys.__stderr__.write(buf.getvalue())
    return 1 if _FAILED_JOBS else 0


if __name__ == "__main__":
    sys.exit(cli())
