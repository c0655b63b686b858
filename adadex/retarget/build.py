"""HumanDemo -> RobotReference: hand retargeting, arm IK, minimum-jerk smoothing, FK after smoothing, cache."""

from __future__ import annotations

import hashlib
import json
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from adadex.demos.human_demo import DemoError, HumanDemo
from adadex.optional import optional_import
from adadex.retarget.arm import ArmSettings, pose_error, solve_arm
from adadex.retarget.hand import HandSettings, retarget_hand, wrist_to_base
from adadex.retarget.kinematics import hand_bounds, matrix_from_quat_wxyz, robot_kinematics, se3_to_pose
from adadex.retarget.reference import ReferenceError, RobotReference
from adadex.retarget.smoothing import SmoothSettings, min_jerk_smooth
from adadex.robot import expand_hand

pin = optional_import("pinocchio", "building robot references (retargeting)", "pin")

# Bump when the algorithm changes in a way that changes outputs: part of the cache key.
RETARGET_VERSION = 1

DATA_DIR = Path(__file__).resolve().parents[1] / "data"
DEMO_DIR = DATA_DIR / "demos"
REFERENCE_DIR = DATA_DIR / "references"


@dataclass(frozen=True)
class RetargetSettings:
    hand: HandSettings = field(default_factory=HandSettings)
    arm: ArmSettings = field(default_factory=ArmSettings)
    smooth: SmoothSettings = field(default_factory=SmoothSettings)
    # Pre-grasp heuristic (used only when the demo's provenance has no "pregrasp_frame"): the object
    # "moves" once it is pregrasp_move_threshold m from its first pose; pre-grasp = that frame minus
    # pregrasp_margin_s seconds. Project choice.
    pregrasp_move_threshold: float = 0.005
    pregrasp_margin_s: float = 0.3

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    def digest(self) -> str:
        blob = json.dumps({"settings": self.to_dict(), "version": RETARGET_VERSION}, sort_keys=True)
        return hashlib.sha256(blob.encode()).hexdigest()


def cache_key(demo_bytes: bytes, settings: RetargetSettings) -> str:
    h = hashlib.sha256()
    h.update(demo_bytes)
    h.update(settings.digest().encode())
    return h.hexdigest()


def pregrasp_index(demo: HumanDemo, s: RetargetSettings) -> tuple[int, str]:
    """(index, how it was chosen)."""
    T = demo.num_frames
    if "pregrasp_frame" in demo.provenance:
        k = int(demo.provenance["pregrasp_frame"])
        if not 0 <= k < T:
            raise DemoError(f"demo {demo.name!r}: provenance pregrasp_frame {k} outside [0, {T})")
        return k, "provenance"
    disp = np.linalg.norm(demo.object_pose[:, :3] - demo.object_pose[0, :3], axis=-1)
    moving = np.nonzero(disp > s.pregrasp_move_threshold)[0]
    margin = int(round(s.pregrasp_margin_s * demo.fps))
    if moving.size:
        return max(0, int(moving[0]) - 1 - margin), "object_motion"
    # object never moves: the frame where the fingertips come closest to the object centre, minus the margin
    d = np.linalg.norm(demo.fingertips - demo.object_pose[:, None, :3], axis=-1).mean(axis=1)
    return max(0, int(np.argmin(d)) - margin), "closest_fingertips"


def build_reference(
    demo: HumanDemo, settings: RetargetSettings | None = None, demo_sha256: str | None = None
) -> RobotReference:
    """Retarget one demo. Deterministic for a given demo + settings."""
    s = settings or RetargetSettings()
    demo.validate()
    k = robot_kinematics()
    T = demo.num_frames
    wrist_R = matrix_from_quat_wxyz(demo.wrist_quat)
    human_tips = demo.fingertips

    # 1. floating hand
    hand = retarget_hand(human_tips, demo.wrist, wrist_R, s.hand)
    # 2. arm IK to the floating base poses
    arm = solve_arm(hand.base_pos, hand.base_rot, s.arm)
    # 3. minimum-jerk smoothing of the 13 actuated values, re-clip, re-impose the mimic rule
    q13 = np.concatenate([arm.q, hand.actuated], axis=1)
    q13s = min_jerk_smooth(q13, demo.fps, s.smooth)
    lo_a, hi_a = hand_bounds()
    q13s[:, :7] = np.clip(q13s[:, :7], k.arm_lower, k.arm_upper)
    q13s[:, 7:] = np.clip(q13s[:, 7:], lo_a, hi_a)
    qpos = np.concatenate([q13s[:, :7], expand_hand(q13s[:, 7:])], axis=1)

    # 4. everything FK-based from the final (smoothed) joints
    obj_R = matrix_from_quat_wxyz(demo.object_pose[:, 3:])
    base_pose = np.empty((T, 7))
    tips_rel = np.empty((T, 5, 7))
    tip_err = np.empty((T, 5))
    ik_pos = np.empty(T)
    ik_rot = np.empty(T)
    for t in range(T):
        base, tips = k.fk(qpos[t])
        base_pose[t] = se3_to_pose(base)
        ik_pos[t], ik_rot[t] = pose_error(base, pin.SE3(hand.base_rot[t], hand.base_pos[t]))
        T_obj_inv = pin.SE3(obj_R[t], demo.object_pose[t, :3]).inverse()
        for i, tip in enumerate(tips):
            tips_rel[t, i] = se3_to_pose(T_obj_inv * tip)
            tip_err[t, i] = np.linalg.norm(tip.translation - human_tips[t, i])
    k_pre, k_how = pregrasp_index(demo, s)
    p_h, _ = wrist_to_base(demo.wrist, wrist_R, s.hand)

    provenance = {
        "demo_name": demo.name,
        "demo_source": demo.provenance.get("source"),
        "demo_provenance": demo.provenance,
        "demo_sha256": demo_sha256,
        "settings": s.to_dict(),
        "settings_hash": s.digest(),
        "cache_key": None,
        "retarget_version": RETARGET_VERSION,
        "pregrasp_rule": k_how,
        "stats": {
            "frames": T,
            "fingertip_err_mean_mm": float(1e3 * tip_err.mean()),
            "fingertip_err_max_mm": float(1e3 * tip_err.max()),
            "fingertip_err_per_finger_mm": [float(v) for v in 1e3 * tip_err.mean(axis=0)],
            "floating_hand_tip_err_mean_mm": float(1e3 * hand.tip_err.mean()),
            "ik_raw_max_pos_mm": float(1e3 * arm.err_pos.max()),
            "ik_raw_max_rot_deg": float(np.degrees(arm.err_rot.max())),
            "ik_max_pos_mm": float(1e3 * ik_pos.max()),
            "ik_max_rot_deg": float(np.degrees(ik_rot.max())),
            "base_to_wrist_mean_mm": float(1e3 * np.linalg.norm(hand.base_pos - p_h, axis=-1).mean()),
            "hand_evals": int(hand.evals),
            "ik_iters": int(arm.iters),
        },
    }
    return RobotReference(
        name=demo.name,
        object_id=demo.object_id,
        qpos=qpos,
        fingertip_rel_obj=tips_rel,
        hand_base_pose=base_pose,
        object_pose=demo.object_pose.copy(),
        pregrasp_index=k_pre,
        fingertip_err=tip_err.mean(axis=1),
        ik_err_pos=ik_pos,
        ik_err_rot=ik_rot,
        fps=float(demo.fps),
        provenance=provenance,
    )


# ------------------------------------------------------------------------------------------ cache
def demo_names() -> list[str]:
    try:
        from adadex.demos import DEMO_NAMES  # the demos teammate's list, when present

        return list(DEMO_NAMES)
    except ImportError:
        return sorted(p.stem for p in DEMO_DIR.glob("*.npz"))


def demo_path(name: str) -> Path:
    return DEMO_DIR / f"{name}.npz"


def reference_path(name: str) -> Path:
    return REFERENCE_DIR / f"{name}.npz"


def _read_cached(path: Path, key: str) -> RobotReference | None:
    if not path.exists():
        return None
    try:
        ref = RobotReference.load(path)
    except ReferenceError:
        return None  # unreadable cache entry: rebuild
    return ref if ref.provenance.get("cache_key") == key else None


def build_cached(
    demo_file: str | Path,
    settings: RetargetSettings | None = None,
    out: str | Path | None = None,
    force: bool = False,
) -> tuple[RobotReference, bool]:
    """Reference for a demo file, from the cache when its key matches. Returns (reference, was_cached)."""
    s = settings or RetargetSettings()
    demo_file = Path(demo_file)
    if not demo_file.exists():
        raise DemoError(f"demo file not found: {demo_file}")
    data = demo_file.read_bytes()
    key = cache_key(data, s)
    demo = HumanDemo.load(demo_file)
    out = Path(out) if out is not None else reference_path(demo.name)
    if not force:
        ref = _read_cached(out, key)
        if ref is not None:
            return ref, True
    ref = build_reference(demo, s, demo_sha256=hashlib.sha256(data).hexdigest())
    ref.provenance["cache_key"] = key
    ref.save(out)
    return ref, False


def load_reference(name_or_path: str | Path, settings: RetargetSettings | None = None) -> RobotReference:
    """A shipped demo's name -> its reference (rebuilt if missing or the demo/settings changed);
    a path to a reference .npz -> that file."""
    p = Path(name_or_path)
    if p.suffix == ".npz" or p.exists():
        return RobotReference.load(p)
    name = str(name_or_path)
    dp = demo_path(name)
    if not dp.exists():
        raise ReferenceError(f"no demo named {name!r} (looked for {dp}); known: {demo_names()}")
    ref, _ = build_cached(dp, settings)
    return ref


# ------------------------------------------------------------------------------------------ self-check demos
def demo_from_robot(
    qpos: np.ndarray, fps: float = 30.0, object_id: str = "sugar", name: str = "fk_demo", object_pose=None
) -> HumanDemo:
    """A HumanDemo whose wrist and fingertips come from robot FK of `qpos` [T, 17] (exactly reachable).

    The wrist pose is the base pose mapped back through R_WRIST_TO_BASE (zero base_offset); the other
    keypoints are placed on the wrist-fingertip segments (retargeting reads only wrist + fingertips).
    """
    from adadex.demos.human_demo import FINGERTIP_KEYPOINTS
    from adadex.retarget.hand import R_WRIST_TO_BASE
    from adadex.retarget.kinematics import quat_wxyz_from_matrix

    k = robot_kinematics()
    qpos = np.asarray(qpos, dtype=np.float64)
    T = qpos.shape[0]
    kp = np.empty((T, 21, 3))
    wq = np.empty((T, 4))
    for t in range(T):
        base, tips = k.fk(qpos[t])
        wrist = base.translation
        kp[t, 0] = wrist
        for i, tip in enumerate(tips):
            j = FINGERTIP_KEYPOINTS[i]
            for m, frac in enumerate((0.4, 0.6, 0.8)):
                kp[t, j - 3 + m] = wrist + frac * (tip.translation - wrist)
            kp[t, j] = tip.translation
        wq[t] = quat_wxyz_from_matrix(base.rotation @ R_WRIST_TO_BASE.T)
    if object_pose is None:
        c = kp[-1, list(FINGERTIP_KEYPOINTS)].mean(axis=0)
        object_pose = np.tile(np.concatenate([c, [1.0, 0.0, 0.0, 0.0]]), (T, 1))
    return HumanDemo(
        name=name, object_id=object_id, keypoints=kp, wrist_quat=wq, object_pose=object_pose, fps=fps,
        provenance={"source": "synthetic", "generator": "adadex.retarget.build.demo_from_robot"},
    )


def example_robot_motion(T: int = 60) -> np.ndarray:
    """A smooth [T, 17] robot motion inside the limits: the arm moves ~10 cm, the hand closes."""
    from adadex.retarget.arm import REST_ARM_Q

    u = np.linspace(0.0, 1.0, T)
    u = 10 * u**3 - 15 * u**4 + 6 * u**5  # minimum-jerk profile
    a0 = np.asarray(REST_ARM_Q)
    a1 = a0 + np.array([0.15, 0.25, -0.1, 0.3, 0.1, -0.2, 0.2])
    arm = a0 + u[:, None] * (a1 - a0)
    h0 = np.array([-0.6, 0.3, 0.1, 0.1, 0.1, 0.1])
    h1 = np.array([-1.3, 1.0, 1.2, 1.3, 1.3, 1.2])
    hand = h0 + u[:, None] * (h1 - h0)
    return np.concatenate([arm, expand_hand(hand)], axis=1)
