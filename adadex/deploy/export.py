"""Deployment export: estimated object pose -> sim rollout of one skill -> joint trajectory for a tracking controller.

As in the paper's real-robot pipeline: a pose estimator gives the object's pose in the table frame,
the sim object is put there, the chosen skill runs one 80-step episode, and the robot's joint
positions become tracking targets for the real arm + hand.

Files written to OUT (all atomically):
  trajectory.csv   header `t,<17 REFERENCE_JOINTS>`; one row per control step, t in seconds (0, 0.05, ...)
  trajectory.npz   t [N], qpos [N, 17], joint_names [17], targets [N-1, 17] (NaN for policy steps),
                   obj_pose [N, 7], object_pose_matrix [4, 4], skill, executor, control_freq
  export.json      provenance: skill, executor, steps, lifted, lift_m, video, git commit
  rollout.mp4      only where rendering works
"""

from __future__ import annotations

import csv
import io
import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from adadex.geometry import matrix_to_quat_np
from adadex.io import atomic_path, write_json_atomic, write_text_atomic
from adadex.robot import REFERENCE_JOINTS
from adadex.skills.library import Skill, SkillError, SkillLibrary
from adadex.skills.protocol import CONTROL_FREQ, HORIZON, Rollout, git_commit, make_executor, set_object_pose, track


class DeployError(SkillError):
    """A bad pose file or export problem, in one line."""


ROT_TOL = 1e-3  # max |R^T R - I| entry and |det R - 1| accepted for a rotation


def load_object_pose(path: str | Path) -> np.ndarray:
    """4x4 homogeneous object pose (table frame) from a .txt/.csv (whitespace or commas) or .npy file."""
    path = Path(path)
    if not path.is_file():
        raise DeployError(f"object pose file not found: {path}")
    try:
        if path.suffix == ".npy":
            m = np.load(path, allow_pickle=False)
        else:
            m = np.loadtxt(io.StringIO(path.read_text().replace(",", " ")), dtype=np.float64, ndmin=2)
    except Exception as e:
        raise DeployError(f"cannot read object pose {path}: {type(e).__name__}") from None
    return validate_pose_matrix(np.asarray(m, dtype=np.float64), str(path))


def validate_pose_matrix(m: np.ndarray, where: str = "object pose") -> np.ndarray:
    if m.size == 16 and m.shape != (4, 4):
        m = m.reshape(4, 4)
    if m.shape != (4, 4):
        raise DeployError(f"{where}: expected a 4x4 matrix, got shape {list(m.shape)}")
    if not np.all(np.isfinite(m)):
        raise DeployError(f"{where}: contains NaN or inf")
    if not np.allclose(m[3], [0, 0, 0, 1], atol=1e-6):
        raise DeployError(f"{where}: last row must be 0 0 0 1, got {m[3].tolist()}")
    r = m[:3, :3]
    err = float(np.abs(r.T @ r - np.eye(3)).max())
    det = float(np.linalg.det(r))
    if err > ROT_TOL or abs(det - 1.0) > ROT_TOL:
        raise DeployError(f"{where}: upper-left 3x3 is not a rotation (|R^T R - I| = {err:.2g}, det = {det:.4g})")
    return m


def matrix_to_pose7(m: np.ndarray) -> np.ndarray:
    """4x4 -> [x, y, z, qw, qx, qy, qz] (qw >= 0)."""
    m = np.asarray(m, dtype=np.float64)
    return np.concatenate([m[:3, 3], matrix_to_quat_np(m[:3, :3])])


@dataclass
class Export:
    out_dir: Path
    rollout: Rollout
    times: np.ndarray
    video: Path | None


def _factory(env_factory: Any) -> Any:
    if env_factory is not None:
        return env_factory
    from adadex.skills.protocol import default_env_factory

    return default_env_factory


def _prepare(skill: Skill, pose7: np.ndarray, env_factory: Any, seed: int, render: bool) -> tuple[Any, Any]:
    env = _factory(env_factory)(skill.task, seed=seed, render_mode="rgb_array" if render else None)
    env.unwrapped.set_pose_noise(0.0)
    env.reset(seed=seed)
    return env, set_object_pose(env, pose7)


def _write_video(path: Path, frames: list[np.ndarray]) -> Path | None:
    try:
        import imageio.v2 as imageio

        with atomic_path(path, suffix=".mp4") as tmp:
            imageio.mimwrite(tmp, frames, fps=int(CONTROL_FREQ), macro_block_size=1)
        return path
    except Exception:
        return None


def export_trajectory(
    skill: Skill,
    pose: np.ndarray,
    out_dir: str | Path,
    executor: Any = "policy",
    env_factory: Any = None,
    seed: int = 0,
    video: bool = True,
    horizon: int = HORIZON,
    executor_kwargs: dict[str, Any] | None = None,
) -> Export:
    """Roll out `skill` with the object at `pose` (4x4) and write the joint trajectory files."""
    m = validate_pose_matrix(np.asarray(pose, dtype=np.float64))
    pose7 = matrix_to_pose7(m)
    ex = make_executor(executor, **(executor_kwargs or {})) if isinstance(executor, str) else executor
    env, obs = _prepare(skill, pose7, env_factory, seed, render=video)
    try:
        ro = ex(env, skill, obs, horizon=horizon, render=video)
    finally:
        if hasattr(env, "close"):
            env.close()
    out = Path(out_dir)
    t = np.arange(ro.qpos.shape[0]) / CONTROL_FREQ
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(["t", *REFERENCE_JOINTS])
    for ti, row in zip(t, ro.qpos):
        w.writerow([f"{ti:.3f}", *(f"{v:.6f}" for v in row)])
    write_text_atomic(out / "trajectory.csv", buf.getvalue())
    with atomic_path(out / "trajectory.npz", suffix=".npz") as tmp:
        with open(tmp, "wb") as f:
            np.savez(f, t=t, qpos=ro.qpos, joint_names=np.array(REFERENCE_JOINTS), targets=ro.targets,
                     obj_pose=ro.obj_pose, object_pose_matrix=m, skill=np.array(skill.name),
                     executor=np.array(ex.label), control_freq=np.array(CONTROL_FREQ))
    vid = _write_video(out / "rollout.mp4", ro.frames) if video and ro.frames else None
    kind = getattr(ex, "kind", None)
    if kind == "replay":
        note = ("reference replay: the skill's retargeted demonstration (adadex.retarget reference) played open loop "
                "as joint targets from this object pose; NOT a trained policy, it does not adapt to the pose")
    elif kind == "policy":
        note = "trained policy (adadex.rl.load_policy), deterministic action, closed loop in sim"
    else:
        note = ""
    write_json_atomic(out / "export.json", {
        "skill": skill.name, "task": skill.task, "executor": ex.label, "executor_kind": kind,
        "policies": ex.label, "note": note, "checkpoint": (getattr(ex, "checkpoints", {}) or {}).get(skill.name),
        "seed": seed, "horizon": horizon, "steps": int(ro.qpos.shape[0] - 1),
        "control_freq": CONTROL_FREQ, "joint_names": list(REFERENCE_JOINTS), "lifted": ro.success,
        "lift_m": round(ro.lift, 4), "object_pose_matrix": m.tolist(), "video": vid.name if vid else None,
        "git_commit": git_commit(),
    })
    return Export(out, ro, t, vid)


def load_trajectory(path: str | Path) -> dict[str, Any]:
    path = Path(path)
    if path.suffix == ".csv":
        rows = list(csv.reader(path.read_text().splitlines()))
        if rows[0][1:] != list(REFERENCE_JOINTS):
            raise DeployError(f"{path}: header joints differ from REFERENCE_JOINTS")
        a = np.array(rows[1:], dtype=np.float64)
        return {"t": a[:, 0], "qpos": a[:, 1:]}
    with np.load(path, allow_pickle=False) as z:
        return {k: z[k] for k in z.files}


def replay_trajectory(skill: Skill, pose: np.ndarray, qpos: np.ndarray, env_factory: Any = None,
                      seed: int = 0) -> Rollout:
    """Replay an exported trajectory in sim as joint targets (step t targets row t + 1)."""
    pose7 = matrix_to_pose7(validate_pose_matrix(np.asarray(pose, dtype=np.float64)))
    env, obs = _prepare(skill, pose7, env_factory, seed, render=False)
    try:
        return track(env, obs, np.asarray(qpos, dtype=np.float64)[1:])
    finally:
        if hasattr(env, "close"):
            env.close()


def main_export(skill_name: str, pose_file: str, out_dir: str, executor: str = "policy",
                manifest: str | None = None, video: bool = True, seed: int = 0, runs_dir: str | None = None,
                device: str = "cpu") -> dict[str, Any]:
    skill = SkillLibrary.load(manifest).get(skill_name)
    if executor == "none":
        raise DeployError("export needs an executor that runs the skill: policy or replay")
    kw = {"device": device, "root": runs_dir} if executor == "policy" else {}
    ex = export_trajectory(skill, load_object_pose(pose_file), out_dir, executor=executor, video=video, seed=seed,
                           executor_kwargs=kw)
    return json.loads((ex.out_dir / "export.json").read_text())
