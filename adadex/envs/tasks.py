"""The 11 AdaDex tasks (object + the reference of the same name) and `make_env`."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from adadex.envs.spec import BACKENDS, CONTROL_FREQ, HORIZON
from adadex.objects import OBJECTS

ENV_TASKS: tuple[str, ...] = tuple(f"{o}_pose{k}" for o in ("mustard", "bleach", "cracker", "sugar") for k in (1, 2))
SKILL_TASKS: tuple[str, ...] = ("bleach_bottom", "bleach_upper_middle", "bleach_lying")
TASKS: tuple[str, ...] = ENV_TASKS + SKILL_TASKS


def task_object(task: str) -> str:
    """Object name of a task; one-line ValueError for an unknown task."""
    if task not in TASKS:
        raise ValueError(f"unknown task {task!r}; known tasks: {', '.join(TASKS)}")
    return task.split("_", 1)[0]


def resolve_task(task: str, reference=None):
    """(object name, RobotReference). `reference` may be a RobotReference, a path, or None (shipped one)."""
    obj = task_object(task)
    from adadex.retarget.reference import RobotReference

    if reference is None:
        try:
            from adadex.retarget import load_reference
        except ImportError as e:  # the retarget package predates load_reference
            raise RuntimeError(f"cannot load the reference of task {task!r}: {e}") from None
        reference = load_reference(task)
    elif isinstance(reference, (str, Path)):
        reference = RobotReference.load(reference)
    if not isinstance(reference, RobotReference):
        raise TypeError(f"reference must be a RobotReference or a path, got {type(reference).__name__}")
    if reference.object_id not in (obj, OBJECTS[obj].ycb_folder):
        raise ValueError(f"task {task!r} needs a {obj} reference, got object_id {reference.object_id!r} ({reference.name!r})")
    return obj, reference


def make_env(
    task: str,
    num_envs: int = 1,
    sim_backend: str = "cpu",
    reward_cfg=None,
    horizon: int = HORIZON,
    control_freq: int = CONTROL_FREQ,
    seed: int | None = None,
    render_mode: str | None = None,
    reference=None,
    pos_noise_max: float | None = None,
    yaw_noise_max_deg: float | None = None,
    **kwargs,
):
    """The ManiSkill env of one task (gym.make of AdaDexGrasp-v0, TimeLimit = horizon), wrapped in
    adadex.envs.wrappers: NanGuard (outermost: `env.nan_resets`) and, for action_mode="residual",
    ResidualActions (residual_scale).

    reward_cfg=None -> sparse success reward; else the dense reward of adadex.rewards.build_reward.
    `seed` seeds the first reset (call env.reset(seed=seed) yourself to reseed later).
    pos_noise_max (m) / yaw_noise_max_deg: the initial-pose noise range at sigma = 1 (P_max, Theta_max;
    None = the env's 0.05 m / 30 deg); a run passes curriculum.p_max / theta_max_deg (adadex.config.env_spec).
    """
    import gymnasium as gym

    import adadex.envs.grasp_env  # noqa: F401  (registers the env and the agent)
    from adadex.envs.wrappers import ACTION_MODES, NanGuard, ResidualActions

    task_object(task)
    action_mode, residual_scale = kwargs.pop("action_mode", "delta"), float(kwargs.pop("residual_scale", 1.0))
    if action_mode not in ACTION_MODES:
        raise ValueError(f"action_mode must be one of {ACTION_MODES}, got {action_mode!r}")
    backend = BACKENDS.get(sim_backend, sim_backend)
    kwargs.setdefault("obs_mode", "state")
    kwargs.setdefault("control_mode", "pd_joint_delta_pos")
    kwargs.setdefault("reward_mode", "sparse" if reward_cfg is None else "dense")
    if pos_noise_max is not None:
        kwargs["pos_noise_max"] = float(pos_noise_max)
    if yaw_noise_max_deg is not None:
        kwargs["yaw_noise_max_deg"] = float(yaw_noise_max_deg)
    env = gym.make(
        "AdaDexGrasp-v0",
        num_envs=num_envs,
        sim_backend=backend,
        render_mode=render_mode,
        max_episode_steps=horizon,
        task=task,
        reference=reference,
        reward_cfg=reward_cfg,
        horizon=horizon,
        control_freq=control_freq,
        **kwargs,
    )
    if action_mode == "residual":
        env = ResidualActions(env, residual_scale)
    env = NanGuard(env, kwargs.get("nan_policy", "raise"))
    if seed is not None:
        env.reset(seed=seed)
    return env


def reference_schedule(reference, horizon: int, hold: int = 10, control_freq: int = CONTROL_FREQ) -> np.ndarray:
    """Reference frame index per control step t: the frame the robot should have reached when step t ends.

    References built with a real-time timing (provenance ``"schedule": "realtime"``, adadex.retarget.build)
    are played at their own frame rate: step t ends at time (t + 1) / control_freq, i.e. frame
    round((t + 1) * fps / control_freq), held at the last frame. Older references (no such key) keep the
    schedule their results were produced with: the whole reference spread over horizon - hold steps, then held.
    """
    t = np.arange(horizon)
    last = reference.num_frames - 1
    prov = getattr(reference, "provenance", None) or {}
    if prov.get("schedule") == "realtime":
        return np.clip(np.round((t + 1) * float(reference.fps) / control_freq), 0, last).astype(int)
    span = max(horizon - hold - 1, 1)
    return np.clip(np.round(t / span * last), 0, last).astype(int)


def render_camera_image(env) -> np.ndarray:
    """HxWx3 uint8 image of sub-env 0 from the fixed human-view camera (for the skill selector)."""
    base = env.unwrapped
    try:
        img = base.render_rgb_array()
    except Exception as e:
        raise RuntimeError(f"rendering failed ({type(e).__name__}: {str(e).splitlines()[0] if str(e) else ''}); "
                           "is a Vulkan device (GPU or Mesa lavapipe) available?") from None
    arr = img.cpu().numpy() if hasattr(img, "cpu") else np.asarray(img)
    if arr.ndim == 4:
        arr = arr[0]
    return np.ascontiguousarray(arr[..., :3]).astype(np.uint8)


def vulkan_device_reason() -> str | None:
    """None when SAPIEN finds a render device, else the reason (for pytest skips)."""
    try:
        import sapien

        sapien.render.RenderSystem()
    except Exception as e:  # no Vulkan ICD / device
        return f"no Vulkan render device: {type(e).__name__}: {str(e).splitlines()[0] if str(e) else ''}"
    return None
