"""`make_env`: the ManiSkill env of one of the 11 AdaDex tasks (adadex.envs.registry), with the suite's wrappers."""

from __future__ import annotations

import numpy as np

from adadex.envs.registry import task_object
from adadex.envs.spec import BACKENDS, CONTROL_FREQ, HORIZON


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
    ResidualActions (residual_scale; residual_lead: the base target's look-ahead in steps, 0 by default, "auto" = the replay's PD-lag lead).

    reward_cfg=None -> sparse success reward; else the dense reward of adadex.rewards.build_reward.
    `seed` seeds the first reset (call env.reset(seed=seed) yourself to reseed later).
    pos_noise_max (m) / yaw_noise_max_deg: the initial-pose noise range at sigma = 1 (P_max, Theta_max;
    None = the env's 0.05 m / 30 deg); a run passes curriculum.p_max / theta_max_deg (adadex.run_config.env_spec).
    """
    import gymnasium as gym

    import adadex.envs.grasp_env  # noqa: F401  (registers the env and the agent)
    from adadex.envs.wrappers import ACTION_MODES, NanGuard, ResidualActions

    task_object(task)
    action_mode, residual_scale = kwargs.pop("action_mode", "delta"), float(kwargs.pop("residual_scale", 1.0))
    residual_lead = kwargs.pop("residual_lead", 0)
    if residual_lead == "auto":  # the open-loop replay's PD-lag lead (adadex.envs.agent.pd_lead_steps)
        from adadex.envs.agent import pd_lead_steps

        residual_lead = pd_lead_steps(control_freq)
    if action_mode not in ACTION_MODES:
        raise ValueError(f"action_mode must be one of {ACTION_MODES}, got {action_mode!r}")
    backend = BACKENDS.get(sim_backend, sim_backend)
    import torch

    # ManiSkill asks for a CUDA render device by default and, without one, warns and falls back to the CPU:
    # ask for the CPU (lavapipe) directly on a machine without CUDA (the same device, without the warning)
    kwargs.setdefault("render_backend", "sapien_cuda" if torch.cuda.is_available() else "sapien_cpu")
    kwargs.setdefault("obs_mode", "state")
    kwargs.setdefault("control_mode", "pd_joint_delta_pos")
    kwargs.setdefault("reward_mode", "sparse" if reward_cfg is None else "dense")
    # An unseeded reset draws its episode seed from the env's own RNG (seeded by the last seeded reset), not from
    # torch's global RNG, which ManiSkill otherwise uses there: without it the initial poses after a protocol's
    # first episode depended on whatever had drawn from torch before (training, another test in the process).
    kwargs.setdefault("enhanced_determinism", True)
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
        env = ResidualActions(env, residual_scale, int(residual_lead))
    env = NanGuard(env, kwargs.get("nan_policy", "raise"))
    if seed is not None:
        env.reset(seed=seed)
    return env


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
