"""Structured-config schemas for `run.py` (registered in Hydra's ConfigStore), each checking its own values; the checks
that span nodes and the values derived from a composed config are adadex.run_config.

The reward and curriculum groups reuse the owning modules' dataclasses (`RewardConfig`, `CurriculumConfig`) as
schemas, so their fields are mirrored in Hydra by construction. Unknown keys and wrong types fail at compose time
(OmegaConf struct + typed fields); each node's dataclass checks its own ranges in `__post_init__` (SELF_CHECKED),
and `validate(cfg)` adds the checks that span nodes, each a one-line ConfigError. The run's identity (config hash,
run folder key, training version) is adadex.run_identity; the command-line and pre-flight checks run.py makes
are adadex.preflight.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from omegaconf import MISSING

import adadex.run_identity  # noqa: F401  (registers the adadex_* resolvers the schema's defaults use)
from adadex.curriculum import CurriculumConfig
from adadex.envs.spec import CONTROL_FREQ, HORIZON
from adadex.rewards.config import RewardConfig


class ConfigError(ValueError):
    """A config value is out of range or inconsistent (one-line message)."""


def _require(ok: bool, message: str) -> None:
    """A config dataclass's own check: ConfigError(message) unless `ok`."""
    if not ok:
        raise ConfigError(message)


def _set(value: Any) -> bool:
    """False for a mandatory value not given yet (MISSING, as in the schema's own defaults)."""
    return value is not None and value != MISSING


@dataclass
class EnvConf:
    name: str = MISSING  # results folder name (= task for the AdaDex envs)
    task: str = MISSING  # adadex.envs task (demo) name
    maniskill_id: str | None = None  # built-in ManiSkill id instead of AdaDexGrasp (dev / tests)
    horizon: int = HORIZON  # control steps per episode (adadex.envs.spec)
    control_freq: int = CONTROL_FREQ  # Hz
    kwargs: dict[str, Any] = field(default_factory=dict)  # extra make_env keyword arguments
    # The robot reference file the env replays / rewards against: null = the shipped one (version 3, refined
    # in simulation, adadex/data/references_refined/<task>.npz, where there is one; else the kinematic one);
    # "v2" = the kinematic reference (adadex/data/references/<task>.npz, rebuilt from the demo when stale);
    # "v1" = the version-1 file kept for re-testing results made before References v2
    # (adadex/data/references_v1/<task>.npz); "v4" = the shipped one with a pre-approach segment in front
    # (adadex/data/references_preapproach/<task>.npz; conf/start/preapproach.yaml); or a path to a reference .npz.
    # Its content hash is recorded as reference_hash.
    reference: str | None = None
    # Project choice: a sub-env whose physics blows up ends its episode as a failure and is counted
    # (train/nan_resets, test_nan_resets) instead of killing the run; "raise" stops at the first one.
    nan_policy: str = "terminate"
    # [ours] training MDP of every PPO variant (the paper is silent): an episode runs its full horizon,
    # success does not end it. A success that ended the episode cut the return there, while the per-step
    # R_c (1 + R_h) kept paying a hovering episode (2 (1 + 50 x 0.19) = 21 a step at 0.19 m): hovering was
    # worth more than lifting (docs/experiments.md). The test protocol then measures the held rate
    # (test_held_rate: still lifted at the last step) beside test_success_rate (lifted at some step).
    stop_at_success: bool = False
    # [ours] the trajectory reward's state ((best matched frame + 1) / frames) in the observation: the reward
    # is Markov in it (ViViDex's mapping reward keeps no state but the step, which `progress` observes)
    observe_reward_state: bool = True

    def __post_init__(self) -> None:
        _require(self.nan_policy in ("raise", "terminate"), f"env.nan_policy must be 'raise' or 'terminate', got {self.nan_policy!r}")
        _require(self.horizon >= 1, f"env.horizon must be >= 1, got {self.horizon}")
        _require(self.control_freq >= 1, f"env.control_freq must be >= 1 Hz, got {self.control_freq}")


COLLECTORS = ("sync", "sync_torchrl", "async")
# The nodes whose dataclass checks its own values (validate builds each with OmegaConf.to_object).
SELF_CHECKED = ("env", "algo", "sim", "budget", "eval", "search", "edit_policy")


@dataclass
class PPOConf:
    """PPO's settings. The update regime [ours] is ManiSkill's CPU PPO example's
    (examples/baselines/ppo/ppo_cpu.py), chosen for 1-2 CPU sub-envs: 3,200-sample batches (budget.rollout_steps
    x sub-envs), 8 epochs x 8 minibatches of 400, gamma 0.8, lambda 0.9 and a KL stop at 0.1. With it this
    trainer learns PushCube-v1 within 1.5-2x that script's steps (the peer check). Rewards are scaled by 0.01
    before GAE and the critic, and the actor's and critic's gradients are clipped apart. The evidence and the
    regimes tried before: docs/experiments.md ("The update regime") and docs/history.md."""

    name: str = "ppo"
    lr: float = 3e-4
    gamma: float = 0.8  # [ours] ManiSkill's for short tasks: the reward is dense, 80-step episodes
    lmbda: float = 0.9  # [ours] ManiSkill's
    clip_epsilon: float = 0.2
    epochs: int = 8  # [ours] ManiSkill's CPU example
    num_minibatches: int = 8  # [ours] minibatches of 400 at 3,200-sample batches
    entropy_coef: float = 0.0
    critic_coef: float = 0.5
    max_grad_norm: float = 0.5
    # [ours] "separate": the actor's and the critic's gradients are each clipped at max_grad_norm (with one
    # clip over both, the critic's gradient of a minibatch holding a reward shrank the actor's step most
    # where it was informative); "joint": one clip over all parameters
    grad_clip: str = "separate"
    normalize_advantage: bool = True
    clip_value: bool = False
    actor_hidden: list[int] = field(default_factory=lambda: [256, 256, 256])
    critic_hidden: list[int] = field(default_factory=lambda: [256, 256, 256])
    # [ours] exp(-1.2) = 0.30 of each joint's action bound: an open-loop replay of the reference with that much
    # noise still lifts mustard_pose1 5 of 5 times, at 0.5 bounds none of three envs lifts (docs/experiments.md,
    # "Why ours does not follow")
    init_log_std: float = -1.2
    norm_obs: bool = True
    samples_mc_entropy: int = 1
    anneal_lr: bool = False
    # [ours] "normal": a Normal in normalised action units whose sample the env clips, log-prob exact at any
    # mean (ManiSkill's PPO baseline); "tanh_normal": TanhNormal, whose recomputed log-prob drifts once the
    # action saturates (adadex.rl.policy)
    action_dist: str = "normal"
    # [ours] stop an update's epochs once a minibatch's approximate KL to the collecting policy exceeds this
    # (CleanRL's target_kl, ManiSkill's 0.1); None: always all epochs x minibatches
    target_kl: float | None = 0.1
    # [ours] rewards are multiplied by this before GAE and the critic (a held lift pays ~62 a step and the
    # trajectory term ~30-45 per new frame, so unscaled returns reach ~1e3-5e3). Logged curves keep raw rewards.
    reward_scale: float = 0.01
    # [ours] warm start (adadex.rl.warmstart; beyond the paper, 0 = off = the paper's method): behaviour
    # cloning of this many noisy open-loop replays of the reference before PPO; every replay step counts
    warmstart_episodes: int = 0
    warmstart_noise: float = 0.2  # action bounds (std) of the replays' execution noise (labels are noise-free)
    warmstart_sigma: float = 0.0  # pose noise of the replays (> 0: the reference moved with the object)
    warmstart_epochs: int = 50
    warmstart_lr: float = 1e-3
    # DAPG-style anchor: PPO's loss + coef * decay^iteration * the cloning loss on the warm start's replays
    warmstart_bc_coef: float = 0.0
    warmstart_bc_decay: float = 1.0
    # sync: collect, then update (on-policy). A resume continues exactly as the uninterrupted run would
    # (CPU sim): every checkpoint is an episode boundary in every run (tests/test_rl_resume_exact.py).
    # The batch is collected by a plain loop (adadex.rl.lean_collector) that gives TorchRL's Collector's
    # batch bit for bit at a fraction of its per-step cost; sync_torchrl: TorchRL's Collector itself (the
    # library path the loop is tested against; also what sync uses for a SerialEnv / ParallelEnv).
    # async: TorchRL's AsyncCollector steps the env in a worker process while the learner updates, so
    # each batch comes from the weights of one update earlier (PPO's ratio uses the stored behaviour
    # log-probs); its runs and resumes are not reproducible. Project choice, not the paper's.
    collector: str = "sync"

    def __post_init__(self) -> None:
        _require(0.0 < self.gamma <= 1.0, f"algo.gamma must be in (0, 1], got {self.gamma}")
        _require(0.0 <= self.lmbda <= 1.0, f"algo.lmbda must be in [0, 1], got {self.lmbda}")
        _require(0.0 < self.clip_epsilon < 1.0, f"algo.clip_epsilon must be in (0, 1), got {self.clip_epsilon}")
        _require(0 < self.lr < float("inf"), f"algo.lr must be > 0, got {self.lr}")
        _require(0 < self.max_grad_norm < float("inf"), f"algo.max_grad_norm must be > 0, got {self.max_grad_norm}")
        _require(self.grad_clip in ("separate", "joint"), f"algo.grad_clip must be 'separate' or 'joint', got {self.grad_clip!r}")
        _require(self.action_dist in ("normal", "tanh_normal"),
                 f"algo.action_dist must be 'normal' or 'tanh_normal', got {self.action_dist!r}")
        _require(0 <= self.entropy_coef < float("inf"), f"algo.entropy_coef must be >= 0 (0: no entropy bonus), got {self.entropy_coef}")
        _require(0 <= self.critic_coef < float("inf"), f"algo.critic_coef must be >= 0, got {self.critic_coef}")
        _require(-20.0 <= self.init_log_std <= 5.0, f"algo.init_log_std must be in [-20, 5], got {self.init_log_std}")
        _require(self.samples_mc_entropy >= 1, f"algo.samples_mc_entropy must be >= 1, got {self.samples_mc_entropy}")
        for key in ("actor_hidden", "critic_hidden"):
            sizes = list(getattr(self, key))
            _require(bool(sizes) and all(int(h) >= 1 for h in sizes),
                     f"algo.{key} must be a non-empty list of layer sizes >= 1, got {sizes}")
        _require(self.collector in COLLECTORS, f"algo.collector must be one of {', '.join(COLLECTORS)}, got {self.collector!r}")
        _require(self.epochs >= 1 and self.num_minibatches >= 1, "algo.epochs and algo.num_minibatches must be >= 1")


@dataclass
class SimConf:
    name: str = "auto"
    backend: str = "auto"  # auto | cpu | physx_cuda (auto: physx_cuda when CUDA is available)
    num_envs: int | None = None  # sub-envs (CPU: worker processes; GPU: one batched sim); None: 1 (cpu) / 4096 (gpu)
    parallel: bool = False  # CPU: ParallelEnv worker processes (True) or in-process SerialEnv (False)
    device: str = "auto"  # policy / learner device (auto: the sim's device)

    def __post_init__(self) -> None:
        _require(self.backend in ("auto", "cpu", "physx_cpu", "physx_cuda", "gpu", "cuda"),
                 f"sim.backend must be cpu or physx_cuda, got {self.backend!r}")
        _require(self.num_envs is None or self.num_envs >= 1, f"sim.num_envs must be >= 1 (or null), got {self.num_envs}")


@dataclass
class BudgetConf:
    name: str = MISSING
    total_steps: int = MISSING  # env steps (frames) summed over sub-envs
    rollout_steps: int = 64  # steps per sub-env per collection (frames_per_batch = rollout_steps * num_envs)
    # set only on the command line (no budget file sets it): overrides sim.num_envs. A budget that
    # needs a sub-env count sets sim.num_envs itself, so an explicit sim.num_envs=N still wins.
    num_envs: int | None = None
    eval_episodes: int = 20  # test episodes (the test uses the training env)
    checkpoint_every: int = 50_000  # env steps between checkpoints (and one at the end)
    log_every: int = 1  # iterations between TensorBoard / curve rows

    def __post_init__(self) -> None:
        _require(not _set(self.total_steps) or self.total_steps >= 1, f"budget.total_steps must be >= 1, got {self.total_steps}")
        _require(self.rollout_steps >= 1, f"budget.rollout_steps must be >= 1, got {self.rollout_steps}")
        _require(self.eval_episodes >= 1, f"budget.eval_episodes must be >= 1, got {self.eval_episodes}")
        _require(self.log_every >= 1, f"budget.log_every must be >= 1, got {self.log_every}")
        _require(self.num_envs is None or self.num_envs >= 1, f"budget.num_envs must be >= 1 (or null), got {self.num_envs}")
        _require(self.checkpoint_every >= 1, f"budget.checkpoint_every must be >= 1, got {self.checkpoint_every}")


@dataclass
class EvalConf:
    sigma: float = 1.0  # test protocol: sigma = 1 (ablations: 0, fixed pose)
    episodes: int | None = None  # None: budget.eval_episodes
    deterministic: bool = True
    # beyond the paper's protocol: also test at every checkpoint before the last (same seed, so the same
    # initial poses as the final test), for a test-success-vs-steps curve (metrics.json "test_curve").
    # Those episodes train nothing; their steps are counted apart ("checkpoint_test_steps").
    at_checkpoints: bool = False
    checkpoint_episodes: int | None = None  # None: the final test's episode count
    # each checkpoint test also runs the sampling policy on the same poses (curve keys stochastic_*): a
    # policy whose samples grasp while its mean does not shows up here
    stochastic_at_checkpoints: bool = True
    # [ours] s: a full-horizon test episode goes on this long with its last command, and test_held_rate is
    # read after it (test_held_at_horizon_rate: before): a real robot must keep the object up after the 4 s, and
    # lifts pass 0.20 m in the last 20 steps. Tests only (training never holds); 0 where episodes stop at success.
    hold_s: float = 2.0
    # [ours] which test poses: "development" (the poses every test used so far, looked at while methods were
    # designed) or "final" (poses no development step used; a result's decisive test, run once per result). The
    # edit policy, the edit search and their baselines (adadex.algos.edit_search.TEST_SEED_BASES) and PPO
    # (adadex.rl.evaluate.protocol_seed) read it.
    pose_split: str = "development"

    def __post_init__(self) -> None:
        _require(0.0 <= self.sigma <= 1.0, f"eval.sigma must be in [0, 1], got {self.sigma}")
        _require(self.episodes is None or self.episodes >= 1,
                 f"eval.episodes must be >= 1 (or null: budget.eval_episodes), got {self.episodes}")
        _require(self.hold_s >= 0.0, f"eval.hold_s must be >= 0 (s), got {self.hold_s}")
        _require(self.pose_split in ("development", "final"),
                 f"eval.pose_split must be development or final, got {self.pose_split!r}")
        _require(self.checkpoint_episodes is None or self.checkpoint_episodes >= 1,
                 f"eval.checkpoint_episodes must be >= 1 (or null: the final test's count), got {self.checkpoint_episodes}")


@dataclass
class LoggerConf:
    name: str = "tensorboard"
    tensorboard: bool = True
    progress_bar: bool = True


# The parameters of a ReferenceEdit an edit search varies (adadex.retarget.edit; also the refinement's CEM).
EDIT_PARAMS = ("approach", "lateral", "height", "squeeze", "extra_lift")


@dataclass
class EditSearchConf:
    """CEM settings and the edit's box (algo=edit_search, beyond the paper; project choices, docs/beyond_paper.md; adadex.algos.edit_search)."""

    population: int = 24  # candidates per generation
    elites: int = 6  # best candidates that define the next mean / std
    smoothing: float = 0.5  # new mean / std = smoothing * elite statistic + (1 - smoothing) * old
    episodes_per_candidate: int = 2  # rollouts (object poses) per candidate
    lower: list[float] = field(default_factory=lambda: [-0.02, -0.05, -0.08, 0.0, 0.0])  # m, m, m, rad, m
    upper: list[float] = field(default_factory=lambda: [0.08, 0.05, 0.04, 1.2, 0.10])
    init_mean: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0, 0.6, 0.03])  # a squeeze is always needed
    uniform_generations: int = 2  # the first generations sample the whole box uniformly (global exploration)
    init_std_fraction: float = 0.35  # initial std as a fraction of the box width
    min_std_fraction: float = 0.1  # floor on the std (keeps exploring)
    lift_credit: float = 0.5  # score of a failure = lift_credit * max_lift / success_lift (< lift_credit) ...
    lift_floor: float = 0.02  # m ... when the object rose at least this much (a push or a tilt scores 0)
    object_centric: bool = True  # replay the reference moved with the object's initial pose
    test_episodes: int = 10  # held-out poses for the mean edit after each generation
    ramp: int = 8  # ReferenceEdit.ramp (frames)
    # the edit the final test uses: "last" = the final CEM mean; "best_heldout" = the generation mean
    # with the highest held-out success (latest among ties), its held-out steps counted. The held-out
    # reset seeds are disjoint from the final test's, so at sigma > 0 this is model selection on a
    # validation set; at sigma = 0 both are the same single fixed-pose case. Project choice.
    select: str = "last"
    # control steps by which the open-loop replay commands the reference ahead of the PD drives' lag
    # (adadex.envs.replay.replay_trace): null = pd_lead_steps (2 at 20 Hz, the replay's default); 0 = no lead,
    # the replay of searches recorded without replay_lead (retest passes 0 for them; docs/history.md).
    replay_lead: int | None = None

    def __post_init__(self) -> None:
        _require(1 <= self.elites <= self.population,
                 f"search.elites must be in [1, search.population], got {self.elites} / {self.population}")
        _require(self.episodes_per_candidate >= 1, f"search.episodes_per_candidate must be >= 1, got {self.episodes_per_candidate}")
        _require(self.select in ("last", "best_heldout"), f"search.select must be last or best_heldout, got {self.select!r}")
        _require(self.lift_floor >= 0, f"search.lift_floor must be >= 0 (m), got {self.lift_floor}")
        n, names = len(EDIT_PARAMS), ", ".join(EDIT_PARAMS)
        _require(len(self.init_mean) == n, f"search.init_mean must be {n} values ({names})")
        _require(len(self.lower) == n and len(self.upper) == n and all(h > lo for lo, h in zip(self.lower, self.upper)),
                 f"search.lower / search.upper must be {n} values ({names}) with upper > lower")


@dataclass
class EditPolicyConf:
    """A pose-conditioned edit policy (algo=edit_policy, beyond the paper; adadex.algos.edit_policy): one decision per
    episode, PPO on a one-step MDP. Every value is the project's choice (docs/beyond_paper.md)."""

    decisions_per_batch: int = 32  # episodes (one decision each) per PPO iteration
    epochs: int = 8  # PPO epochs per batch
    minibatch_size: int = 16
    lr: float = 3e-4
    clip_epsilon: float = 0.2
    hidden: list[int] = field(default_factory=lambda: [64, 64])  # actor and critic MLPs (Tanh)
    init_log_std: float = -0.7  # the pre-squash std of the TanhNormal policy starts at exp(-0.7) = 0.5
    # the edit = init_mean + action * half_range (action in [-1, 1]^5, EDIT_PARAMS order): a box around the
    # shipped reference's own grasp (zero edit) for the refined references
    init_mean: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0, 0.0, 0.0])
    # the box's half widths; not wider, because PPO's exploration noise scales with the box (a box twice as wide
    # trained worse: docs/history.md)
    half_range: list[float] = field(default_factory=lambda: [0.03, 0.03, 0.03, 0.4, 0.05])  # m, m, m, rad, m
    # rad: > 0 adds a sixth action, grasp_yaw (the hand trajectory turned about the object's vertical axis) in
    # [-range, +range] around 0; 0 = the five EDIT_PARAMS only (every edit-policy result before it)
    grasp_yaw_range: float = 0.0
    lift_credit: float = 0.5  # reward of a failure = lift_credit * max_lift / success_lift, as the CEM search ...
    lift_floor: float = 0.02  # m ... when the object rose at least this much
    collision_coef: float = 0.5  # reward - collision_coef * min(depth / collision_depth, 1) ...
    collision_depth: float = 0.01  # m ... depth = how far the planned fingertips or hand base go below the table
    test_every: int = 5  # iterations between held-out tests of the deterministic policy (not counted)
    test_episodes: int = 10
    wide_test_scale: float = 1.5  # a last test at this multiple of the pose-noise range (0: none)
    ramp: int = 8  # ReferenceEdit.ramp (frames)
    replay_lead: int | None = None  # as search.replay_lead (null: pd_lead_steps)
    # [ours] the object's initial pose the policy reads (and moves the reference to) is an estimate: the
    # true one + Gaussian error of std [mm on each horizontal axis, deg of yaw], drawn per episode from its reset
    # seed, in training and every test; a real robot gets a pose estimate (the paper's FoundationPose). The final
    # test also runs exact (test_exact_*). [0, 0]: the simulator's pose (every edit-policy result before it).
    pose_estimate_noise: list[float] = field(default_factory=lambda: [5.0, 3.0])

    def __post_init__(self) -> None:
        _require(len(self.pose_estimate_noise) == 2 and all(float(v) >= 0 for v in self.pose_estimate_noise),
                 f"edit_policy.pose_estimate_noise must be [mm, deg], both >= 0, got {list(self.pose_estimate_noise)}")
        _require(self.grasp_yaw_range >= 0, f"edit_policy.grasp_yaw_range must be >= 0 (rad), got {self.grasp_yaw_range}")
        _require(self.lift_floor >= 0, f"edit_policy.lift_floor must be >= 0 (m), got {self.lift_floor}")
        n, names = len(EDIT_PARAMS), ", ".join(EDIT_PARAMS)
        _require(len(self.init_mean) == n and len(self.half_range) == n and all(h > 0 for h in self.half_range),
                 f"edit_policy.init_mean / half_range must be {n} values ({names}), half_range > 0")
        for key in ("decisions_per_batch", "epochs", "minibatch_size", "test_every", "test_episodes"):
            _require(int(getattr(self, key)) >= 1, f"edit_policy.{key} must be >= 1, got {getattr(self, key)}")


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
    edit_policy: EditPolicyConf = field(default_factory=EditPolicyConf)  # algo=edit_policy (beyond the paper)
    exp_name: str = "ours"
    sweep_name: str = "single"
    seed: int = 0
    # results/ (committed, read by `make tables`) for a declared table sweep (conf/sweep/*.yaml), else
    # outputs/results (git-ignored): a trial run never lands in the tables. An explicit results_dir= wins.
    results_dir: str = "${adadex_results_dir:}"
    runs_dir: str = "runs"  # checkpoints, TensorBoard, Hydra logs (not committed)
    # Keyed by budget and config hash (the last part), so different configs never share a checkpoint;
    # the seed folder above it links checkpoint.pt / config.yaml of the last completed run (run.py).
    # A single run's default hydra.run.dir; in a multirun hydra.sweep.dir/subdir give the same path.
    run_dir: str = "${runs_dir}/${sweep_name}/${exp_name}/${env.name}/seed_${seed}/${adadex_run_key:}"
    resume: str = "auto"  # auto | true | false
    sparse_reward: bool = False  # True: env's sparse success reward (reward_cfg=None)
    # A run whose results_dir could be committed (inside the repository, not git-ignored) is refused on a
    # tree with uncommitted changes; true records it anyway, labelled dirty in metrics.json and every table.
    allow_dirty: bool = False
    # One result per config: a run whose result folder holds a completed result of another config is
    # refused; true replaces that result (adadex.results.claim_result_dir).
    overwrite: bool = False
    fail_at_step: int | None = None  # testing hook: raise after this many env steps


def register_configs() -> None:
    from hydra.core.config_store import ConfigStore

    cs = ConfigStore.instance()
    cs.store(name="run_schema", node=RunConfig)
    # One `env` option per AdaDex task (env=<task>), from the task registry instead of a two-line YAML per
    # task; conf/env/ keeps only envs that set more (pickcube: a built-in ManiSkill env).
    from adadex.envs.registry import TASKS

    for task in TASKS:
        cs.store(group="env", name=task, node={"name": task, "task": task})
