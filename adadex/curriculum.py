"""Curriculum over the initial-pose noise factor sigma (DESIGN.md section 5)."""

from __future__ import annotations

from dataclasses import dataclass

from adadex.envs.spec import POS_NOISE_MAX, YAW_NOISE_MAX_DEG

MODES = ("fixed", "curriculum", "direct")

# [ours] The paper sweeps the success threshold zeta but reports no values; this grid spans
# "advance early" (0.5) to "advance only when nearly solved" (0.9).
ZETA_GRID: tuple[float, ...] = (0.5, 0.6, 0.7, 0.8, 0.9)


@dataclass
class CurriculumConfig:
    mode: str = "curriculum"  # "fixed": sigma = 0 always; "direct": sigma = 1 always; "curriculum"
    zeta: float = 0.8  # [ours, from ZETA_GRID] success-rate threshold that advances sigma
    increment: float = 0.01  # [paper] sigma step
    window: int = 100  # [ours] finished episodes in the recent success rate
    fixed_fraction: float = 0.4  # [paper] 80M of 200M steps at the fixed pose before the curriculum
    min_episodes_between_updates: int = 100  # [ours] fresh episodes needed between two increments
    clear_window_on_update: bool = True  # [ours] judge each new sigma only on episodes played at it
    p_max: float = POS_NOISE_MAX  # [paper-level, DESIGN] max xy offset (m) at sigma = 1 (adadex.envs.spec)
    theta_max_deg: float = YAW_NOISE_MAX_DEG  # [paper-level, DESIGN] max yaw offset (deg) at sigma = 1

    def __post_init__(self) -> None:
        if self.mode not in MODES:
            raise ValueError(f"CurriculumConfig.mode must be one of {MODES}, got {self.mode!r}")
        if not 0.0 < self.zeta < 1.0:
            raise ValueError(f"CurriculumConfig.zeta must be in (0, 1), got {self.zeta}")
        if not self.increment > 0.0:
            raise ValueError(f"CurriculumConfig.increment must be > 0, got {self.increment}")
        if self.window < 1:
            raise ValueError(f"CurriculumConfig.window must be >= 1, got {self.window}")
        if not 0.0 <= self.fixed_fraction <= 1.0:
            raise ValueError(f"CurriculumConfig.fixed_fraction must be in [0, 1], got {self.fixed_fraction}")
        if self.min_episodes_between_updates < 0:
            raise ValueError(f"CurriculumConfig.min_episodes_between_updates must be >= 0, got {self.min_episodes_between_updates}")
        if not 0.0 <= self.p_max < float("inf"):
            raise ValueError(f"CurriculumConfig.p_max must be a finite value >= 0 (m), got {self.p_max}")
        if not 0.0 <= self.theta_max_deg <= 180.0:
            raise ValueError(f"CurriculumConfig.theta_max_deg must be in [0, 180] (deg), got {self.theta_max_deg}")

    def env_kwargs(self) -> dict[str, float]:
        """The env's pose-noise range at sigma = 1 (AdaDexGraspEnv / make_env keyword arguments)."""
        return {"pos_noise_max": float(self.p_max), "yaw_noise_max_deg": float(self.theta_max_deg)}


def with_pose_noise_kwargs(cfg: CurriculumConfig, env_kwargs: dict | None) -> dict:
    """env_kwargs + cfg.env_kwargs(): the curriculum's P_max / Theta_max reach the env that samples the poses.

    A value already in env_kwargs (e.g. `env.kwargs.pos_noise_max`) must agree with the curriculum's,
    else ValueError: two knobs for one range, one of them silently ignored, is what this replaces.
    """
    out = dict(env_kwargs or {})
    for key, value in cfg.env_kwargs().items():
        if key in out and float(out[key]) != value:
            name = "p_max" if key == "pos_noise_max" else "theta_max_deg"
            raise ValueError(f"env.kwargs.{key}={out[key]} disagrees with curriculum.{name}={value}; set only curriculum.{name}")
        out[key] = value
    return out


def _flatten_successes(episode_successes) -> list[bool]:
    if episode_successes is None:
        return []
    if hasattr(episode_successes, "detach"):  # torch tensor (any device): one transfer per call
        episode_successes = episode_successes.detach().flatten().cpu().tolist()
    elif hasattr(episode_successes, "tolist"):  # numpy
        episode_successes = episode_successes.reshape(-1).tolist()
    return [bool(s) for s in episode_successes]


class Curriculum:
    """Noise factor sigma for the initial object pose.

    Stage 1 (global_step < fixed_fraction * total_steps): sigma = 0. After it, each `update` call
    where the window is full, at least `min_episodes_between_updates` episodes finished since the
    last increment, and the window's success rate exceeds zeta raises sigma by `increment` (at most
    one increment per call, capped at 1). sigma = n_increments * increment, so no float drift.
    "fixed": sigma = 0 always; "direct": sigma = 1 always. The window is tracked in every mode.
    """

    def __init__(self, cfg: CurriculumConfig, total_steps: int):
        if total_steps < 0:
            raise ValueError(f"total_steps must be >= 0, got {total_steps}")
        self.cfg = cfg
        self.total_steps = int(total_steps)
        self.n_increments = 0
        self.window: list[bool] = []
        self.episodes_since_update = 0
        self.total_episodes = 0
        self.last_step = 0
        self.full_step: int | None = 0 if cfg.mode == "direct" else None  # step when sigma first reached 1

    @property
    def curriculum_start_step(self) -> float:
        return self.cfg.fixed_fraction * self.total_steps

    @property
    def sigma(self) -> float:
        if self.cfg.mode == "direct":
            return 1.0
        if self.cfg.mode == "fixed":
            return 0.0
        return min(1.0, round(self.n_increments * self.cfg.increment, 12))

    @property
    def success_rate(self) -> float:
        """Success rate over the current window (0 when empty)."""
        return sum(self.window) / len(self.window) if self.window else 0.0

    def pose_noise_bounds(self) -> tuple[float, float]:
        """(max |xy offset| in m, max |yaw offset| in deg) at the current sigma."""
        return self.sigma * self.cfg.p_max, self.sigma * self.cfg.theta_max_deg

    def update(self, global_step: int, episode_successes=()) -> float:
        """Add the successes (bools) of episodes finished since the last call; return the new sigma."""
        c = self.cfg
        new = _flatten_successes(episode_successes)
        self.window.extend(new)
        if len(self.window) > c.window:
            del self.window[: len(self.window) - c.window]
        self.episodes_since_update += len(new)
        self.total_episodes += len(new)
        self.last_step = int(global_step)
        if (
            c.mode == "curriculum"
            and self.sigma < 1.0
            and global_step >= self.curriculum_start_step
            and len(self.window) >= c.window
            and self.episodes_since_update >= c.min_episodes_between_updates
            and self.success_rate > c.zeta
        ):
            self.n_increments += 1
            self.episodes_since_update = 0
            if c.clear_window_on_update:
                self.window.clear()
            if self.sigma >= 1.0 and self.full_step is None:
                self.full_step = int(global_step)
        return self.sigma

    def state_dict(self) -> dict:
        return {
            "n_increments": self.n_increments,
            "sigma": self.sigma,
            "window": list(self.window),
            "episodes_since_update": self.episodes_since_update,
            "total_episodes": self.total_episodes,
            "last_step": self.last_step,
            "full_step": self.full_step,
            "total_steps": self.total_steps,
            "mode": self.cfg.mode,
        }

    def load_state_dict(self, state: dict) -> None:
        if state.get("mode", self.cfg.mode) != self.cfg.mode:
            raise ValueError(f"curriculum state is for mode {state['mode']!r}, this curriculum is {self.cfg.mode!r}")
        self.n_increments = int(state["n_increments"])
        self.window = [bool(s) for s in state["window"]][-self.cfg.window:]
        self.episodes_since_update = int(state["episodes_since_update"])
        self.total_episodes = int(state["total_episodes"])
        self.last_step = int(state["last_step"])
        self.full_step = None if state["full_step"] is None else int(state["full_step"])
        self.total_steps = int(state.get("total_steps", self.total_steps))
