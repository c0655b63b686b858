"""Structured-config schemas for `run.py` (registered in Hydra's ConfigStore) and range checks.

The reward and curriculum groups reuse the owning modules' dataclasses (`RewardConfig`,
`CurriculumConfig`) as schemas, so their fields are mirrored in Hydra by construction.
Unknown keys and wrong types fail at compose time (OmegaConf struct + typed fields);
`validate(cfg)` adds range checks and returns one-line messages.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass, field
from typing import Any

from omegaconf import MISSING, DictConfig, OmegaConf

from adadex.curriculum import MODES, CurriculumConfig
from adadex.rewards.config import RewardConfig
from adadex.rl.edit_search import EditSearchConf

ALGOS = ("ppo", "edit_search")


class ConfigError(ValueError):
    """A config value is out of range or inconsistent (one-line message)."""


@dataclass
class EnvConf:
    name: str = MISSING  # results folder name (= task for the AdaDex envs)
    task: str = MISSING  # adadex.envs task (demo) name
    maniskill_id: str | None = None  # built-in ManiSkill id instead of AdaDexGrasp (dev / tests)
    horizon: int = 80  # control steps per episode
    control_freq: int = 20  # Hz
    kwargs: dict[str, Any] = field(default_factory=dict)  # extra make_env keyword arguments
    # Project choice: a sub-env whose physics blows up ends its episode as a failure and is counted
    # (train/nan_resets, test_nan_resets) instead of killing the run; "raise" stops at the first one.
    nan_policy: str = "terminate"


@dataclass
class PPOConf:
    name: str = "ppo"
    lr: float = 3e-4
    gamma: float = 0.99
    lmbda: float = 0.95
    clip_epsilon: float = 0.2
    epochs: int = 8
    num_minibatches: int = 8
    entropy_coef: float = 0.0
    critic_coef: float = 0.5
    max_grad_norm: float = 0.5
    normalize_advantage: bool = True
    clip_value: bool = False
    actor_hidden: list[int] = field(default_factory=lambda: [256, 256, 256])
    critic_hidden: list[int] = field(default_factory=lambda: [256, 256, 256])
    init_log_std: float = -0.5
    norm_obs: bool = True
    samples_mc_entropy: int = 1
    anneal_lr: bool = False
    # sync: collect, then update (on-policy, bit-exact resume). async: TorchRL's AsyncCollector steps
    # the env in a worker process while the learner updates, so each batch comes from the weights of
    # one update earlier (PPO's ratio uses the stored behaviour log-probs). Project choice, not the paper's.
    collector: str = "sync"


@dataclass
class SimConf:
    name: str = "auto"
    backend: str = "auto"  # auto | cpu | physx_cuda (auto: physx_cuda when CUDA is available)
    num_envs: int | None = None  # sub-envs (CPU: worker processes; GPU: one batched sim); None: 1 (cpu) / 4096 (gpu)
    parallel: bool = False  # CPU: ParallelEnv worker processes (True) or in-process SerialEnv (False)
    device: str = "auto"  # policy / learner device (auto: the sim's device)


@dataclass
class BudgetConf:
    name: str = MISSING
    total_steps: int = MISSING  # env steps (frames) summed over sub-envs
    rollout_steps: int = 64  # steps per sub-env per collection (frames_per_batch = rollout_steps * num_envs)
    num_envs: int | None = None  # overrides sim.num_envs when set
    eval_episodes: int = 20
    eval_num_envs: int | None = None  # None: same env as training
    checkpoint_every: int = 50_000  # env steps between checkpoints (and one at the end)
    log_every: int = 1  # iterations between TensorBoard / curve rows


@dataclass
class EvalConf:
    sigma: float = 1.0  # test protocol: sigma = 1 (ablations: 0, fixed pose)
    episodes: int | None = None  # None: budget.eval_episodes
    deterministic: bool = True


@dataclass
class LoggerConf:
    name: str = "tensorboard"
    tensorboard: bool = True
    progress_bar: bool = True


@dataclass
class RunConfig:
    env: EnvConf = field(default_factory=EnvConf)
    reward: RewardConfig = field(default_factory=RewardConfig)
    curriculum: CurriculumConfig = field(default_factory=CurriculumConfig)
    algo: PPOConf = field(default_factory=PPOConf)
    sim: SimConf = field(default_factory=SimConf)
    budget: BudgetConf = field(default_factory=BudgetConf)
    eval: EvalConf = field(default_factory=EvalConf)
    logger: LoggerConf = field(default_factory=LoggerConf)
    search: EditSearchConf = field(default_factory=EditSearchConf)  # algo=edit_search (beyond the paper)
    exp_name: str = "ours"
    sweep_name: str = "single"
    seed: int = 0
    results_dir: str = "results"
    runs_dir: str = "runs"  # checkpoints, TensorBoard, Hydra logs (not committed)
    run_dir: str = "${runs_dir}/${sweep_name}/${exp_name}/${env.name}/seed_${seed}"
    resume: str = "auto"  # auto | true | false
    sparse_reward: bool = False  # True: env's sparse success reward (reward_cfg=None)
    fail_at_step: int | None = None  # testing hook: raise after this many env steps


def register_configs() -> None:
    from hydra.core.config_store import ConfigStore

    cs = ConfigStore.instance()
    cs.store(name="run_schema", node=RunConfig)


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


def validate(cfg: DictConfig) -> None:
    """Range and consistency checks; raise ConfigError with one line naming the problem."""
    c = cfg.curriculum
    if c.mode not in MODES:
        raise ConfigError(f"curriculum.mode must be one of {MODES}, got {c.mode!r}")
    if not 0.0 < c.zeta < 1.0:
        raise ConfigError(f"curriculum.zeta must be in (0, 1), got {c.zeta}")
    if not 0.0 < c.increment <= 1.0:
        raise ConfigError(f"curriculum.increment must be in (0, 1], got {c.increment}")
    if not 0.0 <= c.fixed_fraction < 1.0:
        raise ConfigError(f"curriculum.fixed_fraction must be in [0, 1), got {c.fixed_fraction}")
    if c.window < 1:
        raise ConfigError(f"curriculum.window must be >= 1, got {c.window}")
    a = cfg.algo
    if a.name not in ALGOS:
        raise ConfigError(f"algo.name must be one of {ALGOS}, got {a.name!r}")
    if a.name == "edit_search":
        sc = cfg.search
        if not 1 <= sc.elites <= sc.population:
            raise ConfigError(f"search.elites must be in [1, search.population], got {sc.elites} / {sc.population}")
        if sc.episodes_per_candidate < 1:
            raise ConfigError(f"search.episodes_per_candidate must be >= 1, got {sc.episodes_per_candidate}")
        if sc.select not in ("last", "best_heldout"):
            raise ConfigError(f"search.select must be last or best_heldout, got {sc.select!r}")
        from adadex.rl.edit_search import PARAMS

        if len(sc.init_mean) != len(PARAMS):
            raise ConfigError(f"search.init_mean must be {len(PARAMS)} values ({', '.join(PARAMS)})")
        if len(sc.lower) != len(PARAMS) or len(sc.upper) != len(PARAMS) or any(h <= lo for lo, h in zip(sc.lower, sc.upper)):
            raise ConfigError(f"search.lower / search.upper must be {len(PARAMS)} values ({', '.join(PARAMS)}) with upper > lower")
    if not 0.0 < a.gamma <= 1.0:
        raise ConfigError(f"algo.gamma must be in (0, 1], got {a.gamma}")
    if not 0.0 <= a.lmbda <= 1.0:
        raise ConfigError(f"algo.lmbda must be in [0, 1], got {a.lmbda}")
    if not 0.0 < a.clip_epsilon < 1.0:
        raise ConfigError(f"algo.clip_epsilon must be in (0, 1), got {a.clip_epsilon}")
    if a.lr <= 0:
        raise ConfigError(f"algo.lr must be > 0, got {a.lr}")
    if a.get("collector", "sync") not in ("sync", "async"):
        raise ConfigError(f"algo.collector must be sync or async, got {a.collector!r}")
    if a.epochs < 1 or a.num_minibatches < 1:
        raise ConfigError("algo.epochs and algo.num_minibatches must be >= 1")
    if cfg.env.nan_policy not in ("raise", "terminate"):
        raise ConfigError(f"env.nan_policy must be 'raise' or 'terminate', got {cfg.env.nan_policy!r}")
    b = cfg.budget
    if b.total_steps < 1:
        raise ConfigError(f"budget.total_steps must be >= 1, got {b.total_steps}")
    if b.rollout_steps < 1:
        raise ConfigError(f"budget.rollout_steps must be >= 1, got {b.rollout_steps}")
    n = num_envs(cfg)
    if n < 1:
        raise ConfigError(f"num_envs must be >= 1, got {n}")
    if a.get("collector", "sync") == "async" and (n != 1 or sim_backend(cfg) not in ("cpu", "physx_cpu")):
        raise ConfigError("algo.collector=async is implemented for the CPU sim with one sub-env (sim.num_envs=1)")
    if (b.rollout_steps * n) % a.num_minibatches:
        raise ConfigError(
            f"frames per batch ({b.rollout_steps} x {n} envs) must be divisible by algo.num_minibatches ({a.num_minibatches})"
        )
    if b.checkpoint_every < 1:
        raise ConfigError(f"budget.checkpoint_every must be >= 1, got {b.checkpoint_every}")
    if not 0.0 <= cfg.eval.sigma <= 1.0:
        raise ConfigError(f"eval.sigma must be in [0, 1], got {cfg.eval.sigma}")
    if str(cfg.resume).lower() not in ("auto", "true", "false"):
        raise ConfigError(f"resume must be auto, true or false, got {cfg.resume!r}")
    if cfg.sim.backend not in ("auto", "cpu", "physx_cpu", "physx_cuda", "gpu", "cuda"):
        raise ConfigError(f"sim.backend must be cpu or physx_cuda, got {cfg.sim.backend!r}")
    if cfg.env.horizon < 1:
        raise ConfigError(f"env.horizon must be >= 1, got {cfg.env.horizon}")
    if cfg.seed < 0:
        raise ConfigError(f"seed must be >= 0, got {cfg.seed}")
    if not cfg.env.maniskill_id:
        tasks = _known_tasks()
        if tasks is not None and cfg.env.task not in tasks:
            raise ConfigError(f"unknown env task {cfg.env.task!r}; known: {', '.join(tasks)}")
    try:
        reward_config(cfg)
    except (TypeError, ValueError) as e:
        raise ConfigError(str(e).splitlines()[0]) from None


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


def reward_config(cfg: DictConfig) -> RewardConfig:
    return RewardConfig(**OmegaConf.to_container(cfg.reward, resolve=True))


def curriculum_config(cfg: DictConfig) -> CurriculumConfig:
    return CurriculumConfig(**OmegaConf.to_container(cfg.curriculum, resolve=True))


# Keys that do not change what is trained / measured (paths, resume policy, logging, test hooks).
_HASH_EXCLUDE = ("results_dir", "runs_dir", "run_dir", "resume", "logger", "fail_at_step", "sweep_name")


def config_hash(cfg: DictConfig) -> str:
    d = OmegaConf.to_container(cfg, resolve=True)
    assert isinstance(d, dict)
    d = {k: v for k, v in d.items() if k not in _HASH_EXCLUDE and k != "hydra"}
    return hashlib.sha256(json.dumps(d, sort_keys=True, default=str).encode()).hexdigest()[:16]


# Set by Hydra (hydra.callbacks in conf/config.yaml) once the primary config composed: run.py's
# cli() condenses errors raised before this point (compose/override errors) to one line.
COMPOSED = [False]

try:
    from hydra.experimental.callback import Callback as _HydraCallback
except Exception:  # noqa: BLE001  pragma: no cover
    _HydraCallback = object  # type: ignore[misc,assignment]


class ComposedCallback(_HydraCallback):  # type: ignore[misc,valid-type]
    def on_run_start(self, config: DictConfig, **kwargs: Any) -> None:
        COMPOSED[0] = True

    def on_multirun_start(self, config: DictConfig, **kwargs: Any) -> None:
        COMPOSED[0] = True
