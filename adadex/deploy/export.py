"""Deployment export: estimated object pose -> sim rollout of one skill -> joint trajectory for a tracking controller.

As in the paper's real-robot pipeline: a pose estimator gives the object's pose in the table frame,
the sim object is put there, the chosen skill runs one 80-step episode, and the robot's joint
positions become tracking targets for the real arm + hand.

Files written to OUT (all atomically):
  trajectory.csv   header `t,<17 REFERENCE_JOINTS>`; one row per control step, t in seconds (0, 0.05, ...)
  trajectory.npz   t [N], qpos [N, 17], joint_names [17], targets [N-1, 17] (NaN for policy steps),
                   obj_pose [N, 7], object_pose_matrix [4, 4], skill, executor, control_freq
  export.json      provenance: skill, executor, steps, start_z_m, lifted, lift_m, max_lift_m, video, git commit
  rollout.mp4      only where rendering works

Refused with one line (DeployError, exit 2 from the CLI), before any env is built or file written: a pose outside
the skill's workspace or not resting on the table (`check_workspace`), and a checkpoint trained on another task or
episode length (`check_trained_for`).
"""

from __future__ import annotations

import csv
import io
import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from adadex.envs.spec import POS_NOISE_MAX, SUCCESS_LIFT, YAW_NOISE_MAX_DEG
from adadex.geometry import matrix_to_quat_np
from adadex.io import atomic_path, write_json_atomic, write_text_atomic
from adadex.robot import REFERENCE_JOINTS
from adadex.skills.library import Skill, SkillError, SkillLibrary, load_skill_policy
from adadex.skills.protocol import CONTROL_FREQ, HORIZON, Rollout, git_commit, make_executor, set_object_pose, track


class DeployError(SkillError):
    """A bad pose file or export problem, in one line."""


ROT_TOL = 1e-3  # max |R^T R - I| entry and |det R - 1| accepted for a rotation

# The deployment workspace: which object poses a skill's sim rollout accepts (all [ours], the paper gives none).
# A skill was trained with its object at the task reference's initial pose +- the paper's pose-noise range
# (POS_NOISE_MAX in x and y, YAW_NOISE_MAX_DEG about z; adadex.envs.spec), resting on the table (top at z = 0),
# and tested out to 1.5x that range (the edit policy's wide test, EditPolicyConf.wide_test_scale); no skill here
# was tested further out, so a pose beyond it is refused rather than rolled out.
WORKSPACE_RANGE_SCALE = 1.5
# Resting on the table: the object origin within REST_Z_TOL of its rest height for that orientation (lowest point
# on the table top, adadex.envs.objects.GraspObject.rest_z), a pose estimate's height error; it is then placed at
# the rest height, as the env's own resets place it (not sunk into the table, which PhysX would throw it out of).
REST_Z_TOL = 0.02  # m
# ... and turned from the skill's start orientation about world z only: a tilt beyond this is a falling object.
TILT_TOL_DEG = 10.0
# A lift above the arm's reach over the table (xArm7 reach 0.7 m + the hand) is the physics throwing the object,
# not a grasp: such a rollout is refused instead of exported as "lifted".
MAX_PLAUSIBLE_LIFT = 1.0  # m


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


def _task_reference(skill: Skill):
    """The reference the skill's env places its object about (the task's shipped one, as the env loads it)."""
    from adadex.retarget import load_reference

    try:
        return load_reference(skill.task)
    except Exception as e:  # a missing or unbuildable reference: one line
        msg = str(e).splitlines()[0] if str(e) else type(e).__name__
        raise DeployError(f"skill {skill.name!r}: cannot load the reference of task {skill.task!r}: {msg}") from None


def check_workspace(skill: Skill, m: np.ndarray) -> np.ndarray:
    """The pose7 to put the object at for a validated 4x4 `m`, or a one-line DeployError naming the pose and the
    allowed range: x, y and yaw within WORKSPACE_RANGE_SCALE x the pose-noise range of the task reference's start
    pose, tilt <= TILT_TOL_DEG, and z within REST_Z_TOL of the rest height (the returned pose has that height)."""
    import torch

    from adadex.envs.object_placement import REST_CLEARANCE
    from adadex.envs.objects import GraspObject
    from adadex.envs.registry import task_object
    from adadex.geometry import quat_to_matrix_np
    from adadex.retarget.edit import object_shift

    ref = _task_reference(skill)
    pose7 = matrix_to_pose7(m)
    nominal = np.asarray(ref.object_pose[0], dtype=np.float64)
    _, yaw = object_shift(ref, pose7)
    d = m[:3, :3] @ quat_to_matrix_np(nominal[3:]).T  # world-frame turn from the start orientation
    tilt = float(np.degrees(np.arccos(np.clip(d[2, 2], -1.0, 1.0))))
    p_max, yaw_max = WORKSPACE_RANGE_SCALE * POS_NOISE_MAX, WORKSPACE_RANGE_SCALE * YAW_NOISE_MAX_DEG
    obj = task_object(skill.task)
    rest = float(GraspObject(obj).rest_z(torch.as_tensor(pose7[None, 3:], dtype=torch.float32))[0]) + REST_CLEARANCE
    x, y, z = (float(v) for v in pose7[:3])
    bad = []
    for axis, v, c in (("x", x, nominal[0]), ("y", y, nominal[1])):
        if abs(v - c) > p_max:
            bad.append(f"{axis} {v:.3f} m outside [{c - p_max:.3f}, {c + p_max:.3f}]")
    if tilt > TILT_TOL_DEG:
        bad.append(f"tilted {tilt:.1f} deg from its start orientation (at most {TILT_TOL_DEG:g})")
    elif abs(np.degrees(yaw)) > yaw_max:
        bad.append(f"yaw {np.degrees(yaw):.1f} deg from its start orientation outside [{-yaw_max:g}, {yaw_max:g}]")
    if abs(z - rest) > REST_Z_TOL:
        where = "under the table top" if z < rest else "above the table"
        bad.append(f"z {z:.3f} m {where}: resting on the table (z = 0) needs z in [{rest - REST_Z_TOL:.3f}, "
                   f"{rest + REST_Z_TOL:.3f}]")
    if bad:
        raise DeployError(f"object pose ({x:.3f}, {y:.3f}, {z:.3f}) m is outside the workspace of skill {skill.name!r}: "
                          f"{'; '.join(bad)} (allowed: the {obj} resting on the table, within +-{p_max:g} m and "
                          f"+-{yaw_max:g} deg of task {skill.task}'s start pose, {WORKSPACE_RANGE_SCALE:g}x its "
                          f"pose-noise range)")
    return np.concatenate([[x, y, rest], pose7[3:]])


def check_trained_for(skill: Skill, executor: Any, horizon: int) -> None:
    """Refuse, before the env is built, a trained policy recorded for another task, episode length or reference
    than the skill's export (the task's shipped reference, which the export's env loads;
    adadex.rl.LoadedPolicy.check_trained_for); one line naming both."""
    if getattr(executor, "kind", None) == "policy":
        load_skill_policy(skill, device=getattr(executor, "device", "cpu"), root=getattr(executor, "root", None),
                          horizon=horizon, reference_hash=_task_reference(skill).content_hash())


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
    """The skill's env, reset at sigma 0, with the object at `pose7` (already checked, check_workspace)."""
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
    pose7 = check_workspace(skill, m)
    ex = make_executor(executor, **(executor_kwargs or {})) if isinstance(executor, str) else executor
    check_trained_for(skill, ex, horizon)
    env, obs = _prepare(skill, pose7, env_factory, seed, render=video)
    try:
        ro = ex(env, skill, obs, horizon=horizon, render=video)
    finally:
        if hasattr(env, "close"):
            env.close()
    check_lift(ro)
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
        "control_freq": CONTROL_FREQ, "joint_names": list(REFERENCE_JOINTS),
        # heights from the object's start on the table (its rest height at the given pose), not absolute z
        "start_z_m": round(float(ro.obj_pose[0, 2]), 4), "lifted": bool(ro.lift >= SUCCESS_LIFT),
        "lift_m": round(ro.lift, 4), "max_lift_m": round(ro.max_lift, 4), "success_lift_m": SUCCESS_LIFT,
        "object_pose_matrix": m.tolist(), "placed_pose7": [round(float(v), 6) for v in pose7],
        "video": vid.name if vid else None,
        "git_commit": git_commit(),
    })
    return Export(out, ro, t, vid)


def check_lift(ro: Rollout) -> None:
    """Refuse a rollout whose object rose higher over its start than the robot can lift it (physics blew up)."""
    if not ro.max_lift <= MAX_PLAUSIBLE_LIFT:
        raise DeployError(f"simulation threw the object {ro.max_lift:.3g} m above its start (more than the "
                          f"{MAX_PLAUSIBLE_LIFT:g} m the robot can lift it): nothing exported")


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
    pose7 = check_workspace(skill, validate_pose_matrix(np.asarray(pose, dtype=np.float64)))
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
