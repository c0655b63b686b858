"""Open-loop replay of a task's reference through the env's delta-action interface (+ video).

The first check that a reference is usable: do its joint targets alone bring the fingertips to the
pre-grasp pose, and do they lift the object? Also the video of the robot replaying a reference.

    python -m adadex.envs replay sugar_pose2 [--sigma 0] [--seed 0] [--video docs/videos]
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from adadex.envs.tasks import reference_schedule
from adadex.robot import ACTUATED_JOINTS, REFERENCE_JOINTS


@dataclass
class ReplayResult:
    success: bool  # lifted >= the env's success height at some step
    max_lift: float  # m
    pregrasp_tip_err: float  # mean fingertip distance (m, object frame) to the reference's pre-grasp frame


def replay_reference(env, reference, horizon: int) -> ReplayResult:
    """Step `env` (already reset, one sub-env) towards the reference's actuated joints, frame by frame
    (reference_schedule spreads the reference over the horizon, then holds), clipped to the action bounds."""
    u = env.unwrapped
    idx = [REFERENCE_JOINTS.index(j) for j in ACTUATED_JOINTS]
    sched = reference_schedule(reference, horizon)
    lo, hi = env.action_space.low, env.action_space.high
    success, max_lift, tip_err = False, 0.0, float("nan")
    pre = reference.pregrasp_index
    for t in range(horizon):
        target = torch.tensor(reference.qpos[sched[t], idx], dtype=torch.float32)
        a = np.clip((target - u.agent.actuated_targets()[0].cpu()).numpy(), lo, hi)
        _, _, term, trunc, info = env.step(a)
        max_lift = max(max_lift, float(info["obj_lift"][0]))
        if sched[t] == pre or (np.isnan(tip_err) and sched[t] > pre):
            d = info["tip_rel_obj"][0, :, :3].cpu().numpy() - reference.fingertip_rel_obj[pre, :, :3]
            tip_err = float(np.linalg.norm(d, axis=-1).mean())
        success = success or bool(info["success"][0])
        if bool(term[0]) or bool(trunc[0]):
            break
    return ReplayResult(success, max_lift, tip_err)


def record_replay(task: str, out_dir: str | Path, sigma: float = 0.0, seed: int = 0, horizon: int = 80) -> Path:
    """Replay `task`'s reference once under ManiSkill's RecordEpisode; returns out_dir/replay_<task>.mp4."""
    import shutil
    import tempfile

    from mani_skill.utils.wrappers import RecordEpisode

    from adadex.envs.tasks import make_env
    from adadex.retarget import load_reference

    ref = load_reference(task)
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(dir=out_dir) as tmp:
        env = make_env(task, reference=ref, horizon=horizon, render_mode="rgb_array")
        env = RecordEpisode(env, tmp, save_trajectory=False, video_fps=20, max_steps_per_video=horizon + 1)
        try:
            env.unwrapped.set_pose_noise(sigma)
            env.reset(seed=seed)
            replay_reference(env, ref, horizon)
        finally:
            env.close()  # flushes the video
        videos = sorted(Path(tmp).glob("*.mp4"))
        if not videos:
            raise RuntimeError(f"no video was written for {task} (is a render device available?)")
        target = out_dir / f"replay_{task}.mp4"
        shutil.move(str(videos[0]), target)  # same folder tree: an atomic rename
    return target
