"""One run as a library call: `train(cfg) -> metrics` (train + evaluate + write results).

run.py is its Hydra front end (composition, the pre-flight callback, one-line errors, multirun exit
codes); the algorithms live in adadex.algos (PPO's trainer and env builders in adadex.algos.ppo):

    from adadex.train import train
    metrics = train(cfg)            # cfg: the composed run config (conf/config.yaml + overrides)

Order of a run (each step before the next is built, as run.py always did): dirty-tree refusal (nothing
recorded), the base metrics keys, `validate(cfg)`, the algorithm (`adadex.algos.algorithm(cfg.algo.name)`) and PPO's
step plan (`adadex.run_config.step_plan`: frames per batch, iterations, total steps, from the config alone),
writable folders, reference hashes, the run-dir lock, seeding; then the algorithm runs and
`write_results` puts metrics.json (+ curve.csv, episode_trace.csv, config.yaml) in
results/<sweep>/<exp>/<env>/seed_<k>[/<variant>], and the seed folder links the latest run.

Failures: a ConfigError is raised (nothing recorded) unless `record_config_errors` (a multirun job: it is
recorded like any failure); any other exception is recorded (metrics.json status "failed", or failed.json
beside a previous good result), reported in one line on stderr, and the failed metrics are returned.
"""

from __future__ import annotations

import json
import os
import sys
import time
import traceback
from pathlib import Path
from typing import Any

from omegaconf import DictConfig, OmegaConf

from adadex.algos import Job, algorithm
from adadex.config import ConfigError
from adadex.io import exclusive_lock, write_json_atomic
from adadex.preflight import check_paths
from adadex.run_config import learner_device, num_envs, reference_source, sim_backend, step_plan, validate
from adadex.run_identity import TRAINING_VERSION, config_hash


def reference_info(cfg: DictConfig) -> dict:
    """reference_hash (DESIGN.md section 7): content hash of the reference file the env loads (shipped or
    env.reference), its retarget version, and for an edit search's artifact (an edited reference) the hash
    of the reference it was edited from. None for a built-in ManiSkill env, which has no reference."""
    if cfg.env.maniskill_id:
        return {"reference_hash": None}
    from adadex.envs.registry import resolve_task
    from adadex.retarget.edit import search_provenance

    src = reference_source(cfg) or OmegaConf.select(cfg, "env.kwargs.reference", default=None)
    ref = resolve_task(cfg.env.task, src)[1]
    from adadex.provenance import repo_relative

    info = {"reference_hash": ref.content_hash(), "reference_version": ref.provenance.get("retarget_version"),
            "reference_file": repo_relative(src) if src else "shipped"}
    searched = search_provenance(ref)
    if searched is not None:
        info["edited_from_reference_hash"] = searched["base_reference_hash"]
    return info


def publish_latest(cfg: DictConfig, run_dir: Path) -> None:
    """In the default layout, point <seed folder>/{checkpoint.pt, config.yaml, latest} at this run
    (relative symlinks; copies where links fail), so consumers of <sweep>/<exp>/<env>/seed_<k>/checkpoint.pt
    (the skill library, load_policy) find the last completed run."""
    seed_dir = Path(str(cfg.runs_dir)) / str(cfg.sweep_name) / str(cfg.exp_name) / str(cfg.env.name) / f"seed_{cfg.seed}"
    try:
        if run_dir.parent.resolve() != seed_dir.resolve():
            return
        for name in ("checkpoint.pt", "config.yaml", "latest"):
            src = run_dir if name == "latest" else run_dir / name
            if not src.exists():
                continue
            tmp = seed_dir / f".{name}.{os.getpid()}.tmp"
            if tmp.is_symlink() or tmp.exists():
                tmp.unlink()
            try:
                os.symlink(run_dir.name if name == "latest" else f"{run_dir.name}/{name}", tmp)
            except OSError:
                if name == "latest":
                    continue
                import shutil

                shutil.copy2(src, tmp)
            os.replace(tmp, seed_dir / name)
    except OSError as e:  # the run itself is complete; only the convenience links are missing
        print(f"[run] note: could not link the latest run in {seed_dir}: {e}", file=sys.stderr, flush=True)


PACE_FILE = ".frames_per_s.json"  # in runs_dir (git-ignored, per machine): the last pace of each kind of run


def _pace_key(cfg: DictConfig) -> str:
    return f"{cfg.algo.name}/{cfg.env.name}/{num_envs(cfg)}envs/{cfg.budget.rollout_steps}"


def time_estimate(cfg: DictConfig, steps: int) -> str:
    """"about N min on this machine" from the frames/s the last run of this kind here measured, or a note
    that the [progress] lines will give the time left."""
    try:
        fps = float(json.loads((Path(str(cfg.runs_dir)) / PACE_FILE).read_text())[_pace_key(cfg)])
    except (OSError, ValueError, KeyError, TypeError):
        return "time on this machine unknown until the first checkpoint (each [progress] line gives the time left)"
    return f"about {steps / fps / 60:.0f} min on this machine (its last run of this kind: {fps:.0f} frames/s)"


def remember_pace(cfg: DictConfig, fps: Any) -> None:
    """Record a finished run's frames/s for time_estimate; best effort (a read-only runs_dir records nothing)."""
    if not isinstance(fps, (int, float)) or not fps > 0:
        return
    path = Path(str(cfg.runs_dir)) / PACE_FILE
    try:
        try:
            paces = json.loads(path.read_text())
            paces = paces if isinstance(paces, dict) else {}
        except (OSError, ValueError):
            paces = {}
        paces[_pace_key(cfg)] = round(float(fps), 1)
        write_json_atomic(path, paces)
    except OSError:
        pass


class RunDirBusy(RuntimeError):
    pass


def lock_run_dir(run_dir: Path):
    """Hold an exclusive lock on <run_dir>/.lock for the whole job: two runs of one config (the same
    keyed run dir, e.g. a sweep over resume / logger / fail_at_step, which the key leaves out) must not
    write one checkpoint at the same time. The lock dies with the process."""
    return exclusive_lock(run_dir / ".lock", lambda: RunDirBusy(
        f"run dir {run_dir} is in use by another run of the same config; wait for it or give this one its own "
        "folder (hydra.run.dir=...)"))


def one_line(exc: BaseException) -> str:
    msg = str(exc).strip().splitlines()
    return f"{type(exc).__name__}: {msg[0] if msg else ''}".strip()


# ---------------------------------------------------------------------------------------------- the run
def train(cfg: DictConfig, run_dir: str | Path | None = None, variant: str | None = None,
          record_config_errors: bool = False) -> dict:
    """Train + evaluate + write results for one (exp, env, seed); returns the metrics dict (what
    metrics.json holds). `run_dir`: checkpoints / TensorBoard (default cfg.run_dir; run.py passes Hydra's
    job folder); `variant`: the result sub-folder of a multirun job. See the module docstring for failures."""
    import torch

    from adadex.provenance import dirty_tree_refusal, git_commit, is_dirty, machine, portable_path, versions
    from adadex.results import (
        ResultFolderBusy,
        claim_result_dir,
        release_result_dir,
        result_dir,
        write_failure,
        write_results,
    )
    from adadex.rl.ppo import seed_everything

    t0 = time.time()
    out_dir: Path | None = None
    base: dict = {}
    lock = result_lock = None
    try:
        commit = git_commit()
        refusal = dirty_tree_refusal(str(cfg.results_dir), bool(cfg.get("allow_dirty", False)), commit)
        if refusal:  # before anything is written: a refused run records nothing
            raise ConfigError(refusal)
        base = {
            "exp": cfg.exp_name, "env": cfg.env.name, "seed": int(cfg.seed), "budget": cfg.budget.name,
            "sweep": cfg.sweep_name, "git_commit": commit, "machine": machine(), "versions": versions(),
            "training_version": TRAINING_VERSION,
        }
        if is_dirty(commit):
            base["allow_dirty"] = bool(cfg.get("allow_dirty", False))
        try:  # a name that would leave results_dir is refused by validate() below; record nothing then
            out_dir = result_dir(cfg.results_dir, cfg.sweep_name, cfg.exp_name, cfg.env.name, cfg.seed, variant)
        except ValueError:
            out_dir = None
        base["variant"] = variant
        base["config_hash"] = config_hash(cfg)
        validate(cfg)
        run = algorithm(cfg.algo.name)  # imports the shipped algorithms on first use (torch, the env)
        plan = step_plan(cfg)  # from the config alone, before any env or trainer is built
        if cfg.algo.name == "ppo":
            asked = int(cfg.budget.total_steps)
            rounded = "" if plan.total_steps == asked else \
                f" (budget.total_steps {asked} rounded up to whole batches)"
            print(f"[run] budget {cfg.budget.name}: {plan.total_steps} env steps, {plan.iterations} batches of "
                  f"{plan.frames_per_batch}{rounded}; {time_estimate(cfg, plan.total_steps)}", flush=True)
        run_dir = Path(cfg.run_dir) if run_dir is None else Path(run_dir)
        base["run_dir"] = portable_path(run_dir, cfg.runs_dir)  # portable in committed results
        check_paths(cfg, run_dir)  # before any training: an unwritable folder is found now, not after
        try:  # one result per config, one writer per results folder, a killed write repaired
            if out_dir is not None:
                result_lock = claim_result_dir(out_dir, "config_hash", base["config_hash"],
                                               bool(cfg.get("overwrite", False)))
        except (ValueError, ResultFolderBusy) as e:
            out_dir = None  # that folder is another run's: this one records nothing there
            raise ConfigError(str(e)) from None
        base.update(reference_info(cfg))
        config_text = OmegaConf.to_yaml(cfg, resolve=True)  # written beside metrics.json
        lock = lock_run_dir(run_dir)
        device = learner_device(cfg)
        job = Job(cfg=cfg, run_dir=run_dir, base=base, device=device, sim_backend=sim_backend(cfg),
                  num_envs=num_envs(cfg), plan=plan)
        if device == "cpu":
            torch.set_num_threads(1)
        seed_everything(int(cfg.seed))
        outcome = run(job)
        metrics = {**base, **outcome.metrics}
        metrics["run_dir"] = portable_path(metrics.get("run_dir", run_dir), cfg.runs_dir)  # whichever algorithm named it
        write_results(out_dir, metrics, outcome.curve, trace=outcome.trace, config=config_text, artifacts=outcome.artifacts)
        (out_dir / "failed.json").unlink(missing_ok=True)
        publish_latest(cfg, run_dir)
        if cfg.algo.name == "ppo" and isinstance(metrics.get("wall_clock_s"), (int, float)) and metrics["wall_clock_s"] > 0:
            remember_pace(cfg, metrics["total_steps"] / metrics["wall_clock_s"])  # training and tests, all resumes
        held = metrics.get("test_held_rate")
        held = f"test_held_rate={held:.3f} " if isinstance(held, (int, float)) else ""
        print(f"[run] {cfg.exp_name}/{cfg.env.name}/seed_{cfg.seed}: test_success_rate={metrics['test_success_rate']:.3f} {held}"
              f"{outcome.summary} -> {out_dir}", flush=True)
        return metrics
    except Exception as exc:  # noqa: BLE001 - recorded, reported in one line
        line = one_line(exc)
        if isinstance(exc, ConfigError):
            if not record_config_errors:  # a single run with a bad config is no run: nothing goes to results/
                raise
            line = f"config error: {exc}"
        metrics = {**base, "status": "failed", "error": line, "total_steps": 0, "test_success_rate": None,
                   "test_episodes": 0, "wall_clock_s": time.time() - t0}
        metrics.setdefault("config_hash", "unknown")
        metrics.setdefault("reference_hash", None)
        where = None
        if out_dir is not None:
            try:
                where = write_failure(out_dir, metrics)
            except Exception:  # noqa: BLE001
                where = None
        if os.environ.get("ADADEX_TRACEBACK"):
            traceback.print_exc()
        name = "/".join(str(OmegaConf.select(cfg, k, default="?", throw_on_resolution_failure=False))
                        for k in ("exp_name", "env.name"))
        print(f"[run] FAILED {name}/seed_{OmegaConf.select(cfg, 'seed', default='?', throw_on_resolution_failure=False)}: "
              f"{line} ({f'recorded in {where}' if where else 'not recorded'})", file=sys.stderr, flush=True)
        return metrics
    finally:
        release_result_dir(result_lock)
        if lock is not None:
            lock.close()
