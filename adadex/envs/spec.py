"""`EnvSpec`: everything that decides which env a run steps, built once from the run config.

Task, episode length, control rate, sub-envs and sim backend, the reward (or the sparse success reward),
the initial-pose noise range at sigma = 1, the reference file and the env's extra options (action mode,
object-centric reference, NaN policy). Every factory layer (the ManiSkill env, the TorchRL adapter,
the edit search's replay env, the warm start's demo env, the skill protocol) takes a spec instead of its
own keyword arguments with their own defaults; the defaults below are the only ones.

The module is light (no ManiSkill import): the config schema and the curriculum read its constants;
`adadex.run_config.env_spec(cfg)` builds a run's spec from its composed config.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Any

HORIZON = 80  # control steps per episode (paper: 4 s at 20 Hz)
CONTROL_FREQ = 20  # Hz
POS_NOISE_MAX = 0.05  # m, P_max: initial xy offset range at sigma = 1 (paper: U(-5 cm, +5 cm) sigma)
YAW_NOISE_MAX_DEG = 30.0  # deg, Theta_max at sigma = 1 (paper)
SUCCESS_LIFT = 0.20  # m (paper)
BACKENDS = {"cpu": "physx_cpu", "physx_cpu": "physx_cpu", "gpu": "physx_cuda", "cuda": "physx_cuda",
            "physx_cuda": "physx_cuda"}


@dataclass(frozen=True)
class EnvSpec:
    """The env of a run (picklable: an async collector's worker builds its env from it)."""

    task: str
    horizon: int = HORIZON
    control_freq: int = CONTROL_FREQ
    num_envs: int = 1
    backend: str = "cpu"  # cpu | gpu (or ManiSkill's physx_cpu / physx_cuda)
    parallel: bool | None = None  # CPU with num_envs > 1: worker processes (True / None) or in-process (False)
    reward: Any = None  # adadex.rewards.RewardConfig; None = the sparse success reward
    pos_noise_max: float = POS_NOISE_MAX
    yaw_noise_max_deg: float = YAW_NOISE_MAX_DEG
    reference: Any = None  # a reference .npz path or RobotReference; None = the task's shipped one
    maniskill_id: str | None = None  # a built-in ManiSkill env instead of the AdaDex task (dev / tests)
    # the TorchRL adapter ends an episode at its first success (ManiSkill's convention) or runs the full horizon
    stop_at_success: bool = True
    kwargs: dict = field(default_factory=dict)  # more AdaDexGraspEnv options (action_mode, object_centric, ...)

    def __post_init__(self) -> None:
        if self.backend not in BACKENDS:
            raise ValueError(f"EnvSpec.backend must be one of {', '.join(BACKENDS)}, got {self.backend!r}")
        if self.horizon < 1 or self.control_freq < 1 or self.num_envs < 1:
            raise ValueError(f"EnvSpec: horizon, control_freq and num_envs must be >= 1, got "
                             f"{self.horizon}, {self.control_freq}, {self.num_envs}")

    @property
    def sim_backend(self) -> str:
        """ManiSkill's name of the backend."""
        return BACKENDS[self.backend]

    @property
    def gpu(self) -> bool:
        return self.sim_backend == "physx_cuda"

    def replace(self, **changes) -> EnvSpec:
        """A copy with `changes`; `kwargs` entries given as kwargs={...} are merged into the current ones."""
        if "kwargs" in changes:
            changes["kwargs"] = {**self.kwargs, **changes["kwargs"]}
        return replace(self, **changes)

    def make(self, num_envs: int | None = None, seed: int | None = None, render_mode: str | None = None):
        """The raw (gymnasium) ManiSkill env of this spec, `num_envs` sub-envs (default: the spec's)."""
        n = self.num_envs if num_envs is None else int(num_envs)
        if self.maniskill_id:
            import gymnasium as gym
            import mani_skill.envs  # noqa: F401  (registers the built-in envs)
            import torch

            kwargs = {"render_backend": "sapien_cuda" if torch.cuda.is_available() else "sapien_cpu", **self.kwargs}
            return gym.make(self.maniskill_id, obs_mode="state", sim_backend=self.sim_backend, num_envs=n,
                            max_episode_steps=self.horizon, render_mode=render_mode, **kwargs)
        from adadex.envs.tasks import make_env

        return make_env(self.task, num_envs=n, sim_backend=self.sim_backend, reward_cfg=self.reward,
                        horizon=self.horizon, control_freq=self.control_freq, seed=seed, render_mode=render_mode,
                        reference=self.reference, pos_noise_max=self.pos_noise_max,
                        yaw_noise_max_deg=self.yaw_noise_max_deg, **self.kwargs)
