"""One run as a library call: `train(cfg) -> metrics` (train + evaluate + write results).

run.py is its Hydra front end (composition, the pre-flight callback, one-line errors, multirun exit
codes); the benchmarks build their trainer with `build_trainer` / `build_env_factory` from here, so a
run is assembled in one place:

    from adadex.train import train
    metrics = train(cfg)            # cfg: the composed run config (conf/config.yaml + overrides)

Order of a run (each step before the next is built, as run.py always did): dirty-tree refusal (nothing
recorded), the base metrics keys, `validate(cfg)`, the algorithm (`ALGORITHMS[cfg.algo.name]`) and PPO's
step plan (`adadex.config.step_plan`: frames per batch, iterations, total steps, from the config alone),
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
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

from omegaconf import DictConfig, OmegaConf

from adadex.config import (
    ConfigError,
    StepPlan,
    curriculum_config,
    env_kwargs,
    eval_episode_count,
    learner_device,
    num_envs,
    reference_source,
    sim_backend,
    step_plan,
    validate,
)
from adadex.io import exclusive_lock, write_json_atomic
from adadex.preflight import check_paths
from adadex.run_identity import TRAINING_VERSION, config_hash

if TYPE_CHECKING:  # torch / torchrl load on first use
    from torchrl.envs import EnvBase

    from adadex.rl.ppo import PPOTrainer



# ---------------------------------------------------------------------------------------------- pieces
def build_env_factory(cfg: DictConfig, seed: int | None = None) -> Callable[[], EnvBase]:
    """The run's picklable env factory (adadex.rl.torchrl_env.env_factory with `env_kwargs(cfg)`);
    `seed` defaults to cfg.seed."""
    from adadex.rl.torchrl_env import env_factory

    return env_factory(cfg, int(cfg.seed) if seed is None else int(seed), env_kwargs=env_kwargs(cfg))


def build_trainer(cfg: DictConfig, env: EnvBase, run_dir: str | Path, *, device: str | None = None,
                  config_hash: str | None = None, env_factory: Callable[[], EnvBase] | None = None,
                  plan: StepPlan | None = None, reference_hash: str | None = None) -> PPOTrainer:
    """PPOTrainer on `env` with the run's curriculum (Curriculum(cfg.curriculum, planned total steps)),
    constructed with it. `device` defaults to learner_device(cfg), `config_hash` to config_hash(cfg),
    `plan` to step_plan(cfg); an env whose sub-env count differs from the plan's is a ValueError."""
    from adadex.curriculum import Curriculum
    from adadex.rl.ppo import PPOTrainer

    plan = step_plan(cfg) if plan is None else plan
    return PPOTrainer(cfg, env, Path(run_dir), curriculum=Curriculum(curriculum_config(cfg), plan.total_steps),
                      device=learner_device(cfg) if device is None else device,
                      config_hash=_config_hash(cfg) if config_hash is None else config_hash, env_factory=env_factory,
                      reference_hash=reference_hash)


_config_hash = config_hash  # build_trainer's keyword shadows the function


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


# ---------------------------------------------------------------------------------------------- algorithms
@dataclass
class Job:
    """What every algorithm gets. `base` holds the metrics keys every run records; an algorithm may add
    its own (PPO: the pretrain steps of a searched reference edit), which a failure record then keeps."""

    cfg: DictConfig
    run_dir: Path
    base: dict[str, Any]
    device: str
    sim_backend: str
    num_envs: int
    plan: StepPlan  # PPO's step plan (edit_search counts its own steps against budget.total_steps)


@dataclass
class Outcome:
    """An algorithm's result: its metrics keys (after the base ones in metrics.json), curve rows,
    an optional episode trace, and the tail of the one-line progress report."""

    metrics: dict[str, Any]
    curve: list[dict[str, Any]]
    trace: list[dict[str, Any]] | None
    summary: str
    artifacts: dict[str, Any] = field(default_factory=dict)  # file name -> object with save(path), beside metrics.json


def run_ppo(job: Job) -> Outcome:
    """algo=ppo (the paper's method): PPOTrainer with the curriculum, then the test protocol."""
    from adadex.rl.evaluate import evaluate, protocol_seed, stochastic_test
    from adadex.rl.ppo import TEST_CURVE_KEYS
    from adadex.run_logger import RunLogger

    cfg, run_dir, base = job.cfg, job.run_dir, job.base
    src = env_kwargs(cfg).get("reference") if not cfg.env.maniskill_id else None
    if src is not None:  # an edit search's artifact: the search's steps count toward this variant's budget
        from adadex.retarget.edit import search_provenance
        from adadex.retarget.reference import RobotReference

        searched = search_provenance(src if isinstance(src, RobotReference) else RobotReference.load(src))
        if searched is not None:
            base["pretrain_steps"] = int(searched.get("total_steps") or 0)
            base["pretrain_first_success_step"] = searched.get("first_success_step")
    rule = env_kwargs(cfg).get("edit_rule")
    if rule is not None:  # an edit policy's artifact: its training steps count toward this variant's budget
        from adadex.retarget.edit import EditRule

        trained = EditRule.load(rule)
        base["pretrain_steps"] = int(trained.train_steps)
        base["pretrain_first_success_step"] = trained.first_success_step
    make_env = build_env_factory(cfg)
    env = make_env()
    try:
        trainer = build_trainer(cfg, env, run_dir, device=job.device, config_hash=base["config_hash"],
                                env_factory=make_env, plan=job.plan, reference_hash=base.get("reference_hash"))
        trainer.maybe_resume(cfg.resume)
        if int(cfg.algo.get("warmstart_episodes", 0)) > 0 and trainer.global_step == 0:
            from adadex.config import env_spec
            from adadex.rl.torchrl_env import make_torchrl_env

            # the replays run in their own one-sub-env, in-process env; the reference moves with the object
            demo = env_spec(cfg).replace(num_envs=1, parallel=False, kwargs={"object_centric": True})
            demo_env = make_torchrl_env(demo, int(cfg.seed))
            try:
                ws = trainer.warm_start(demo_env)
            finally:
                demo_env.close()
            print(f"[run] warm start: {ws['episodes']} replays at sigma {cfg.algo.warmstart_sigma} ({ws['replay_success']:.0%} "
                  f"succeed), BC loss {ws['bc_loss']:.4f}; the cloned policy's fixed-pose episode: success "
                  f"{ws['test_success']}, demo progress {ws['test_demo_progress']:.2f}; {ws['steps']} steps", flush=True)
        run_dir.mkdir(parents=True, exist_ok=True)
        OmegaConf.save(cfg, run_dir / "config.yaml", resolve=True)
        logger = RunLogger(run_dir / "tb", tensorboard=cfg.logger.tensorboard, progress_bar=cfg.logger.progress_bar,
                           total=trainer.total_steps, initial=trainer.global_step,
                           desc=f"{cfg.exp_name}/{cfg.env.name}/seed_{cfg.seed}")
        try:
            res = trainer.train(logger)
            t_eval = time.time()
            trace: list[dict] = []
            test = evaluate(env, trainer.actor, eval_episode_count(cfg), float(cfg.eval.sigma),
                            deterministic=cfg.eval.deterministic, seed=protocol_seed(int(cfg.seed)), trace=trace)
            # the sampling policy on the same poses, beside the deterministic test (its steps counted apart)
            test.update(stochastic_test(env, trainer.actor, cfg.eval, eval_episode_count(cfg), protocol_seed(int(cfg.seed))))
            eval_s = time.time() - t_eval
            logger.scalars(res.total_steps, {f"test/{k}": v for k, v in test.items()})
        finally:
            logger.close()
    finally:
        try:
            env.close()
        except Exception:  # noqa: BLE001
            pass
    metrics = {
        "status": "ok", "total_steps": res.total_steps, **test,
        "wall_clock_s": res.train_wall_s + eval_s, "train_wall_s": res.train_wall_s, "eval_wall_s": eval_s,
        "frames_per_s": res.frames_per_s, "env_frames_per_s": res.env_frames_per_s,
        "final_sigma": res.sigma, "sigma_full_step": res.sigma_full_step, "iterations": res.iterations,
        "resumed_from": res.resumed_from, "num_envs": job.num_envs, "sim_backend": job.sim_backend,
        "reward_kind": cfg.reward.kind, "curriculum_mode": cfg.curriculum.mode,
        "eval_sigma": float(cfg.eval.sigma), "run_dir": str(run_dir),
    }
    if res.test_curve:  # eval.at_checkpoints (beyond the paper's protocol): the final test is the curve's last row
        final = {"step": res.total_steps, **{k: test[k] for k in TEST_CURVE_KEYS},
                 **{k: v for k, v in test.items() if k.startswith("stochastic_")}, "wall_s": round(eval_s, 2)}
        metrics["test_curve"] = [*res.test_curve, final]
        metrics["checkpoint_test_steps"] = int(sum(r["test_steps"] for r in res.test_curve))
    metrics["warmstart_episodes"] = int(cfg.algo.get("warmstart_episodes", 0))  # 0: trained from scratch
    if res.warmstart is not None:  # beyond the paper: its replay steps are already in total_steps
        metrics["warmstart"] = res.warmstart
        metrics["warmstart_steps"] = int(res.warmstart["steps"])
    return Outcome(metrics, res.curve, trace, f"steps={res.total_steps} wall={metrics['wall_clock_s']:.1f}s")


def run_edit_search(job: Job) -> Outcome:
    """algo=edit_search (beyond the paper): no PPO, a CEM over one reference edit (adadex.retarget.edit_search;
    settings in the `search` node)."""
    from adadex.retarget.edit import EDITED_REFERENCE_NAME
    from adadex.retarget.edit_search import run_edit_search as search

    found, rows, edited = search(job.cfg, job.run_dir, env_kwargs=env_kwargs(job.cfg), config_hash=job.base["config_hash"])
    return Outcome(found, rows, None, f"steps={found['total_steps']} first_success={found['first_success_step']}",
                   artifacts={EDITED_REFERENCE_NAME: edited})


def run_edit_policy(job: Job) -> Outcome:
    """algo=edit_policy (beyond the paper): PPO on a one-step MDP whose action is a reference edit,
    conditioned on the object's initial pose (adadex.rl.edit_policy; settings in the `edit_policy` node)."""
    from adadex.retarget.edit import EDIT_RULE_NAME
    from adadex.rl.edit_policy import run_edit_policy as train_policy

    found, rows, rule = train_policy(job.cfg, job.run_dir, env_kwargs=env_kwargs(job.cfg), config_hash=job.base["config_hash"])
    return Outcome(found, rows, None, f"steps={found['total_steps']} first_success={found['first_success_step']} "
                                      f"test={found['test_success_rate']:.2f}", artifacts={EDIT_RULE_NAME: rule})


ALGORITHMS: dict[str, Callable[[Job], Outcome]] = {"ppo": run_ppo, "edit_search": run_edit_search,
                                                   "edit_policy": run_edit_policy}


def algorithm(name: str) -> Callable[[Job], Outcome]:
    """The runner of algo.name `name`; an unknown name is a one-line ConfigError."""
    try:
        return ALGORITHMS[str(name)]
    except KeyError:
        raise ConfigError(f"unknown algo.name {name!r}; known: {', '.join(ALGORITHMS)}") from None


# ---------------------------------------------------------------------------------------------- the run
def train(cfg: DictConfig, run_dir: str | Path | None = None, variant: str | None = None,
          record_config_errors: bool = False) -> dict:
    """Train + evaluate + write results for one (exp, env, seed); returns the metrics dict (what
    metrics.json holds). `run_dir`: checkpoints / TensorBoard (default cfg.run_dir; run.py passes Hydra's
    job folder); `variant`: the result sub-folder of a multirun job. See the module docstring for failures."""
    import torch

    from adadex.provenance import dirty_tree_refusal, git_commit, is_dirty, machine, repo_relative, versions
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
        run = algorithm(cfg.algo.name)
        plan = step_plan(cfg)  # from the config alone, before any env or trainer is built
        if cfg.algo.name == "ppo":
            asked = int(cfg.budget.total_steps)
            rounded = "" if plan.total_steps == asked else \
                f" (budget.total_steps {asked} rounded up to whole batches)"
            print(f"[run] budget {cfg.budget.name}: {plan.total_steps} env steps, {plan.iterations} batches of "
                  f"{plan.frames_per_batch}{rounded}; {time_estimate(cfg, plan.total_steps)}", flush=True)
        run_dir = Path(cfg.run_dir) if run_dir is None else Path(run_dir)
        base["run_dir"] = repo_relative(run_dir)  # portable in committed results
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
        metrics["run_dir"] = repo_relative(metrics.get("run_dir", run_dir))  # whichever algorithm named it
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
