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

from adadex.envs.registry import reference_schedule
from adadex.envs.spec import HORIZON
from adadex.robot import ACTUATED_JOINTS, REFERENCE_JOINTS


@dataclass
class ReplayResult:
    success: bool  # lifted >= the env's success height at some step
    max_lift: float  # m
    pregrasp_tip_err: float  # mean fingertip distance (m, object frame) to the reference's pre-grasp frame
    # full_horizon replays only: still >= the success height at the horizon's last step (held to the end); with a
    # hold (hold_steps > 0) after that many more control steps of the last command, and held_at_horizon before them
    held: bool | None = None
    held_at_horizon: bool | None = None


@dataclass
class ReplayTrace:
    """Per-step record of one open-loop replay (arrays over the steps actually run)."""

    frames: np.ndarray  # [S] reference frame scheduled for the end of each step
    tips: np.ndarray  # [S, 5, 7] fingertip poses in the object frame after each step
    contacts: np.ndarray  # [S, 5] bool: thumb, index, middle, ring, pinky touching the object
    lift: np.ndarray  # [S] object lift (m)
    success: np.ndarray  # [S] bool
    commanded_delta: np.ndarray  # [S, 13] the action before clipping (rad)
    lead: int

    @property
    def max_lift(self) -> float:
        return float(self.lift.max()) if self.lift.size else 0.0

    def contact_gate(self, min_other: int = 2) -> np.ndarray:
        """[S] bool: the thumb and at least `min_other` other fingers touch (the contact reward's gate)."""
        return self.contacts[:, 0] & (self.contacts[:, 1:].sum(axis=1) >= min_other)


def replay_targets(reference, horizon: int, control_freq: int, lead: int) -> np.ndarray:
    """[horizon, 13] the actuated-joint target an open-loop replay commands at each step: the reference frame
    scheduled `lead` steps later (held at the last step)."""
    idx = [REFERENCE_JOINTS.index(j) for j in ACTUATED_JOINTS]
    sched = reference_schedule(reference, horizon, control_freq=control_freq)
    return np.asarray(reference.qpos, dtype=np.float64)[sched[np.minimum(np.arange(horizon) + lead, horizon - 1)]][:, idx]


def replay_delta(env, target13: np.ndarray) -> np.ndarray:
    """The delta action (before clipping) from the controller's current targets to `target13` (one sub-env)."""
    cur = env.unwrapped.agent.actuated_targets()[0].cpu()
    return (torch.tensor(target13, dtype=torch.float32) - cur).numpy()


def replay_trace(env, reference, horizon: int, lead: int | None = None, on_step=None, action_noise: float = 0.0,
                 rng: np.random.Generator | None = None, full_horizon: bool = False) -> ReplayTrace:
    """Step `env` (already reset, one sub-env) toward the reference's actuated joints: at step t the target
    is the frame scheduled `lead` steps later (default pd_lead_steps), the delta clipped to the action
    bounds. Stops at the first termination (the env ends an episode at success), or with `full_horizon` only
    at a failure or the horizon (the last frame's target is held: does the grasp keep the object up to the
    end?). `on_step(t, info, done)`
    is called after each step (e.g. to render a frame). `action_noise` > 0 adds Gaussian noise of that
    many action bounds (std) to every command before clipping (`rng`, default seeded 0): how much does a
    grasp survive an imperfect follower?"""
    u = env.unwrapped
    if lead is None:
        from adadex.envs.agent import pd_lead_steps

        lead = pd_lead_steps(u.control_freq)
    sched = reference_schedule(reference, horizon, control_freq=u.control_freq)
    targets = replay_targets(reference, horizon, u.control_freq, lead)
    lo, hi = env.action_space.low, env.action_space.high
    rows: dict[str, list] = {k: [] for k in ("frames", "tips", "contacts", "lift", "success", "delta")}
    if action_noise > 0 and rng is None:
        rng = np.random.default_rng(0)
    for t in range(horizon):
        raw = replay_delta(env, targets[t])
        if action_noise > 0:
            raw = raw + action_noise * hi * rng.standard_normal(raw.shape)
        _, _, term, trunc, info = env.step(np.clip(raw, lo, hi))
        rows["frames"].append(int(sched[t]))
        rows["tips"].append(info["tip_rel_obj"][0].cpu().numpy())
        rows["contacts"].append(info["contacts"][0].cpu().numpy())
        rows["lift"].append(float(info["obj_lift"][0]))
        rows["success"].append(bool(info["success"][0]))
        rows["delta"].append(raw)
        done = bool(trunc[0]) or (bool(info["fail"][0]) if full_horizon else bool(term[0]))
        if on_step is not None:
            on_step(t, info, done)
        if done:
            break
    return ReplayTrace(
        frames=np.asarray(rows["frames"], dtype=int), tips=np.asarray(rows["tips"], dtype=np.float64),
        contacts=np.asarray(rows["contacts"], dtype=bool), lift=np.asarray(rows["lift"]),
        success=np.asarray(rows["success"], dtype=bool), commanded_delta=np.asarray(rows["delta"]), lead=int(lead),
    )


def replay_reference(env, reference, horizon: int, lead: int | None = None, full_horizon: bool = False,
                     hold_steps: int = 0) -> ReplayResult:
    """Open-loop replay (replay_trace): success, max lift and the mean fingertip error at the pre-grasp frame.
    With `full_horizon` the replay runs on past a success to the horizon and `held` says whether the object is
    still up at the last step, or with `hold_steps` > 0 after that many more control steps of the last command
    (the env's hold_last_command; the test protocol's eval.hold_s); success, max lift and the tip error are those
    of the steps up to the first success, as without it."""
    tr = replay_trace(env, reference, horizon, lead, full_horizon=full_horizon)
    held = at_horizon = None
    if full_horizon:
        held = at_horizon = bool(tr.success.size == horizon and tr.success[-1])
        if hold_steps and tr.success.size == horizon:
            info = env.unwrapped.hold_last_command(int(hold_steps))
            held = bool(info["success"][0]) and not bool(info["fail"][0])
        first = np.nonzero(tr.success)[0]
        if first.size:  # the replay as a stop-at-success one would have run it
            n = int(first[0]) + 1
            tr = ReplayTrace(tr.frames[:n], tr.tips[:n], tr.contacts[:n], tr.lift[:n], tr.success[:n],
                             tr.commanded_delta[:n], tr.lead)
    pre = reference.pregrasp_index
    tip_err = float("nan")
    at = np.nonzero(tr.frames >= pre)[0]
    if at.size:
        d = tr.tips[at[0], :, :3] - reference.fingertip_rel_obj[pre, :, :3]
        tip_err = float(np.linalg.norm(d, axis=-1).mean())
    return ReplayResult(bool(tr.success.any()), tr.max_lift, tip_err, held, at_horizon)


def record_replay(task: str, out_dir: str | Path, sigma: float = 0.0, seed: int = 0, horizon: int = HORIZON) -> Path:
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
