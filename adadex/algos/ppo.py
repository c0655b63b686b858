"""algo=ppo: the paper's method (and every variant that trains PPO on the grasp MDP): PPOTrainer with the run's
curriculum, then the test protocol. The benchmarks build their trainer and env with `build_trainer` /
`build_env_factory` from here, so a run is assembled in one place."""

from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING

from omegaconf import DictConfig, OmegaConf

from adadex.algos import Job, Outcome, register
from adadex.run_config import (
    StepPlan,
    curriculum_config,
    env_kwargs,
    eval_episode_count,
    learner_device,
    step_plan,
)
from adadex.run_identity import config_hash

if TYPE_CHECKING:  # torch / torchrl load on first use
    from torchrl.envs import EnvBase

    from adadex.rl.ppo import PPOTrainer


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


@register("ppo")
def run_ppo(job: Job) -> Outcome:
    """algo=ppo (the paper's method): PPOTrainer with the curriculum, then the test protocol."""
    from adadex.rl.evaluate import eval_hold_s, evaluate, protocol_seed, stochastic_test
    from adadex.rl.ppo import TEST_CURVE_KEYS
    from adadex.run_config import eval_pose_split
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
            from adadex.rl.torchrl_env import make_torchrl_env
            from adadex.run_config import env_spec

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
            test_seed = protocol_seed(int(cfg.seed), eval_pose_split(cfg))
            test = evaluate(env, trainer.actor, eval_episode_count(cfg), float(cfg.eval.sigma),
                            deterministic=cfg.eval.deterministic, seed=test_seed, trace=trace,
                            hold_s=eval_hold_s(cfg.eval, env))
            # the sampling policy on the same poses, beside the deterministic test (its steps counted apart)
            test.update(stochastic_test(env, trainer.actor, cfg.eval, eval_episode_count(cfg), test_seed))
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
        "eval_sigma": float(cfg.eval.sigma), "run_dir": str(run_dir), "test_pose_split": eval_pose_split(cfg),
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
