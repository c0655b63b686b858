"""A composed run config: the checks that span its nodes (`validate`) and what it resolves to (the sim backend and
learner device, the sub-env count and step plan, the reference file, the env's keyword arguments and spec, the test
protocol's episodes / hold / pose split, the reward and curriculum configs). The schemas are adadex.config.
"""

from __future__ import annotations

from dataclasses import dataclass, fields, is_dataclass
from pathlib import Path
from typing import Any

from omegaconf import DictConfig, OmegaConf

from adadex.config import SELF_CHECKED, ConfigError
from adadex.curriculum import CurriculumConfig
from adadex.envs.spec import EnvSpec
from adadex.rewards.config import RewardConfig
from adadex.run_identity import NAME_RE


def _known_tasks() -> tuple[str, ...] | None:
    try:
        from adadex.envs import TASKS  # type: ignore[attr-defined]

        return tuple(TASKS)
    except Exception:  # noqa: BLE001 - env package not importable / not landed
        try:
            from adadex.demos import DEMO_NAMES  # type: ignore[attr-defined]

            return tuple(DEMO_NAMES)
        except Exception:  # noqa: BLE001
            return None




def _check_name(key: str, value: Any) -> None:
    v = str(value)
    if not NAME_RE.fullmatch(v) or ".." in v:
        raise ConfigError(f"{key} must be a plain name (letters, digits, . _ + - ; no '/' or '..'), got {v!r}")


def unknown_keys(cfg: DictConfig, prefix: str = "") -> list[str]:
    """Keys of `cfg` that its schema dataclasses do not declare (added with `+key=value` at compose time,
    which OmegaConf's struct mode allows). Free-form dict fields (env.kwargs) are not checked."""
    out: list[str] = []
    typ = OmegaConf.get_type(cfg)
    declared = {f.name for f in fields(typ)} if typ is not None and is_dataclass(typ) else None
    for k in cfg.keys():
        k = str(k)
        if not prefix and k == "hydra":
            continue
        if declared is not None and k not in declared:
            out.append(prefix + k)
            continue
        child = cfg._get_node(k)
        if isinstance(child, DictConfig) and not child._is_missing() and not child._is_none():
            ctyp = OmegaConf.get_type(child)
            if ctyp is not None and is_dataclass(ctyp):
                out.extend(unknown_keys(child, prefix + k + "."))
    return out


def validate(cfg: DictConfig) -> None:
    """Range and consistency checks; raise ConfigError with one line naming the problem."""
    extra = unknown_keys(cfg)
    if extra:
        raise ConfigError(f"unknown config key(s) {', '.join(extra)} (not in the schema adadex.config.RunConfig; "
                          "a `+key=value` override only adds keys the suite never reads)")
    for key in ("exp_name", "sweep_name", "env.name"):
        _check_name(key, OmegaConf.select(cfg, key))
    try:  # the curriculum's own dataclass is the one place its ranges are checked
        curriculum_config(cfg)
    except (TypeError, ValueError) as e:
        raise ConfigError(str(e).splitlines()[0].replace("CurriculumConfig.", "curriculum.")) from None
    for node in SELF_CHECKED:  # each node's dataclass checks its own values (__post_init__)
        OmegaConf.to_object(cfg[node])
    a = cfg.algo  # algo.name is checked against the registered algorithms by adadex.preflight / adadex.train
    for node, on in (("search", a.name == "edit_search"), ("edit_policy", a.name == "edit_policy")):
        lead = cfg[node].replay_lead
        if on and lead is not None and not 0 <= lead < cfg.env.horizon:
            raise ConfigError(f"{node}.replay_lead must be null or in [0, env.horizon), got {lead}")
    n = num_envs(cfg)
    if a.get("collector", "sync") == "async" and (n != 1 or sim_backend(cfg) not in ("cpu", "physx_cpu")):
        raise ConfigError(f"algo.collector=async is implemented for the CPU sim with one sub-env (sim.num_envs=1), got {n} sub-envs")
    b = cfg.budget
    if (b.rollout_steps * n) % a.num_minibatches:
        raise ConfigError(
            f"frames per batch ({b.rollout_steps} x {n} envs) must be divisible by algo.num_minibatches ({a.num_minibatches})"
        )
    if str(cfg.resume).lower() not in ("auto", "true", "false"):
        raise ConfigError(f"resume must be auto, true or false, got {cfg.resume!r}")
    if cfg.seed < 0:
        raise ConfigError(f"seed must be >= 0, got {cfg.seed}")
    if cfg.fail_at_step is not None and cfg.fail_at_step < 0:
        raise ConfigError(f"fail_at_step must be >= 0 (or null), got {cfg.fail_at_step}")
    if cfg.env.maniskill_id and OmegaConf.select(cfg, "env.reference", default=None) not in (None, ""):
        raise ConfigError("env.reference applies to the AdaDex tasks only, not to a built-in ManiSkill env (env.maniskill_id)")
    if cfg.env.maniskill_id and int(OmegaConf.select(cfg, "algo.warmstart_episodes", default=0) or 0) > 0:
        raise ConfigError("algo.warmstart_episodes replays an AdaDex task's reference; a built-in ManiSkill env "
                          "(env.maniskill_id) has none: set algo.warmstart_episodes=0")
    if not cfg.env.maniskill_id:
        tasks = _known_tasks()
        if tasks is not None and cfg.env.task not in tasks:
            raise ConfigError(f"unknown env task {cfg.env.task!r}; known: {', '.join(tasks)}")
        reference_source(cfg)
    try:
        reward_config(cfg)
    except (TypeError, ValueError) as e:
        raise ConfigError(str(e).splitlines()[0].replace("RewardConfig.", "reward.")) from None


def sim_backend(cfg: DictConfig) -> str:
    b = str(cfg.sim.backend)
    if b == "auto":
        import torch

        return "physx_cuda" if torch.cuda.is_available() else "cpu"
    return {"gpu": "physx_cuda", "cuda": "physx_cuda", "physx_cpu": "cpu"}.get(b, b)


def learner_device(cfg: DictConfig) -> str:
    d = str(cfg.sim.device)
    if d == "auto":
        return "cuda" if sim_backend(cfg) == "physx_cuda" else "cpu"
    return d


def num_envs(cfg: DictConfig) -> int:
    if cfg.budget.num_envs is not None:
        return int(cfg.budget.num_envs)
    if cfg.sim.num_envs is not None:
        return int(cfg.sim.num_envs)
    return 4096 if sim_backend(cfg) == "physx_cuda" else 1


@dataclass(frozen=True)
class StepPlan:
    """A PPO run's step accounting, fixed by the config before any env or trainer is built:
    frames_per_batch = rollout_steps * num_envs, iterations = ceil(budget.total_steps / frames_per_batch),
    total_steps = iterations * frames_per_batch (what a run ends at, also after any number of resumes)."""

    num_envs: int
    frames_per_batch: int
    iterations: int
    total_steps: int


def step_plan(cfg: DictConfig, n: int | None = None) -> StepPlan:
    """The step plan of `cfg` with `n` sub-envs (default: num_envs(cfg), the sub-envs the run builds)."""
    n = num_envs(cfg) if n is None else int(n)
    frames = int(cfg.budget.rollout_steps) * n
    iterations = max(1, -(-int(cfg.budget.total_steps) // frames))
    return StepPlan(num_envs=n, frames_per_batch=frames, iterations=iterations, total_steps=iterations * frames)


# env.reference=<name> -> adadex/data/<folder>/<task>.npz. null = the shipped one (refined where there is one,
# adadex.retarget.build.load_reference); "v2" = the kinematic reference (no refinement in simulation).
# "v4" = the shipped reference with a pre-approach in front (adadex.retarget.preapproach; conf/start/preapproach.yaml).
REFERENCE_VERSION_DIRS = {"v1": "references_v1", "v2": "references", "v4": "references_preapproach"}


def reference_source(cfg: DictConfig) -> str | None:
    """The reference file a run's env uses (env.reference resolved; a version name -> its kept file), or
    None for the shipped one. ConfigError (one line) when the file does not exist."""
    return reference_file(str(cfg.env.task), OmegaConf.select(cfg, "env.reference", default=None))


def reference_file(task: str, reference: str | None) -> str | None:
    """`reference` as env.reference reads it (null / "" = the shipped one: None; a version name of
    REFERENCE_VERSION_DIRS -> its kept file for `task`, refused when stale; else a path), resolved to its file.
    ConfigError (one line) when the file does not exist."""
    if reference is None or str(reference) == "":
        return None
    v = str(reference)
    if v in REFERENCE_VERSION_DIRS:
        path = Path(__file__).resolve().parent / "data" / REFERENCE_VERSION_DIRS[v] / f"{task}.npz"
    else:
        path = Path(v).expanduser()
    if not path.is_file():
        hint = " (an edit search's artifact: run the edit search first, +exp=demo_edit_oc on this env and seed)" \
            if path.name == "edited_reference.npz" else ""
        raise ConfigError(f"env.reference: no reference file {path} (a .npz path, {', '.join(REFERENCE_VERSION_DIRS)}, "
                          f"or null){hint}")
    if v == "v4":  # built on the shipped reference: never used once that has changed
        from adadex.retarget import load_reference
        from adadex.retarget.preapproach import stale_reason

        why = stale_reason(path, load_reference(task))
        if why:
            raise ConfigError(f"env.reference=v4: {why}")
    if v == "v2":  # the kept kinematic file is a cache of its demo: never use it once the demo has changed
        from adadex.retarget.build import demo_path, stale_reason

        why = stale_reason(path, demo_path(task))
        if why:
            raise ConfigError(f"env.reference=v2: {why}")
    return str(path)


def env_kwargs(cfg: DictConfig) -> dict:
    """The env keyword arguments of a run: env.kwargs, plus env.nan_policy and the reference file
    (env.reference) for an AdaDex task."""
    kwargs = OmegaConf.to_container(cfg.env.kwargs, resolve=True)
    if not cfg.env.maniskill_id:  # the AdaDex task knows the NaN policy; built-in ManiSkill envs do not
        kwargs.setdefault("nan_policy", cfg.env.nan_policy)
        kwargs.setdefault("observe_reward_state", bool(cfg.env.get("observe_reward_state", False)))
        src = reference_source(cfg)
        if src is not None:
            if kwargs.get("reference") not in (None, src):
                raise ConfigError("set the reference file once: env.reference or env.kwargs.reference, not both")
            kwargs["reference"] = src
        rule = kwargs.get("edit_rule")
        if rule is not None and not Path(str(rule)).expanduser().is_file():
            raise ConfigError(f"env.kwargs.edit_rule: no edit rule file {rule} (an edit policy's artifact: run "
                              "that edit policy, +exp=edit_policy or +exp=edit_policy_yaw, on this env and seed first)")
    return kwargs


def env_spec(cfg: DictConfig, env_kwargs_: dict | None = None) -> EnvSpec:
    """The EnvSpec of a composed run config: env.*, sim.*, the reward (or `sparse_reward`), the curriculum's
    pose-noise range (curriculum.p_max / theta_max_deg) and env.reference. `env_kwargs_` defaults to
    env_kwargs(cfg) (env.kwargs + env.nan_policy + the reference file)."""
    kwargs = dict(env_kwargs(cfg) if env_kwargs_ is None else env_kwargs_)
    reference = kwargs.pop("reference", None)
    noise = {}
    if not cfg.env.maniskill_id:  # the AdaDex task samples its initial poses with the curriculum's range
        from adadex.curriculum import with_pose_noise_kwargs

        kwargs = with_pose_noise_kwargs(curriculum_config(cfg), kwargs)
        noise = {"pos_noise_max": kwargs.pop("pos_noise_max"), "yaw_noise_max_deg": kwargs.pop("yaw_noise_max_deg")}
    return EnvSpec(
        task=str(cfg.env.task), horizon=int(cfg.env.horizon), control_freq=int(cfg.env.control_freq),
        num_envs=int(num_envs(cfg)), backend=sim_backend(cfg), parallel=cfg.sim.parallel,
        reward=None if cfg.get("sparse_reward", False) else reward_config(cfg), reference=reference,
        maniskill_id=cfg.env.maniskill_id or None, kwargs=kwargs,
        stop_at_success=bool(cfg.env.get("stop_at_success", True)), **noise,
    )


def eval_episode_count(cfg: DictConfig, at_checkpoint: bool = False) -> int:
    """Episodes of the test protocol: eval.episodes, else budget.eval_episodes; a checkpoint test
    (eval.at_checkpoints) uses eval.checkpoint_episodes when set."""
    if at_checkpoint and OmegaConf.select(cfg, "eval.checkpoint_episodes", default=None) is not None:
        return int(cfg.eval.checkpoint_episodes)
    return int(cfg.eval.episodes if cfg.eval.episodes is not None else cfg.budget.eval_episodes)


def hold_steps(hold_s: float | None, control_freq: int) -> int:
    """Control steps of a test's hold of `hold_s` seconds (eval.hold_s) at `control_freq` Hz."""
    return int(round(float(hold_s or 0.0) * int(control_freq)))


def eval_hold_steps(cfg: DictConfig) -> int:
    """Control steps of the test's hold (eval.hold_s at env.control_freq; 0 for a config without one)."""
    return hold_steps(OmegaConf.select(cfg, "eval.hold_s", default=0.0), int(cfg.env.control_freq))


def eval_pose_split(cfg: DictConfig) -> str:
    """The run config's test pose split (eval.pose_split; development for a config without one)."""
    return str(OmegaConf.select(cfg, "eval.pose_split", default="development") or "development")


def reward_config(cfg: DictConfig) -> RewardConfig:
    return RewardConfig(**OmegaConf.to_container(cfg.reward, resolve=True))


def curriculum_config(cfg: DictConfig) -> CurriculumConfig:
    return CurriculumConfig(**OmegaConf.to_container(cfg.curriculum, resolve=True))
