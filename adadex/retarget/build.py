"""HumanDemo -> RobotReference: hand retargeting, arm IK, minimum-jerk smoothing, FK after smoothing, cache."""

from __future__ import annotations

import hashlib
import json
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from adadex.demos.human_demo import DemoError, HumanDemo
from adadex.objects import object_spec_for
from adadex.optional import optional_import
from adadex.retarget.arm import ArmSettings, pose_error, solve_arm
from adadex.retarget.clearance import clear_palm, palm_clearance
from adadex.retarget.hand import HandSettings, WristOffsetSettings, retarget_hand, solve_wrist_offset, wrist_to_base
from adadex.retarget.kinematics import (
    hand_bounds,
    matrix_from_quat_wxyz,
    quat_wxyz_from_matrix,
    robot_kinematics,
    se3_to_pose,
)
from adadex.retarget.reference import ReferenceError, RobotReference
from adadex.retarget.smoothing import SmoothSettings, min_jerk_smooth
from adadex.robot import expand_hand

pin = optional_import("pinocchio", "building robot references (retargeting)", "pin")

# Bump when the algorithm changes in a way that changes outputs: part of the cache key.
# 1: per-frame retargeting from the human wrist, reference at the demo's frames, spread over the episode.
# 2: per-demo wrist offset, resampled to out_fps, played in real time (provenance "schedule": "realtime").
# 3: as 2, the fingertip poses from the unsqueezed closure (the squeeze only in the joint targets).
# Versions 2 and 3 are the "version 2" references of docs/retargeting.md; 2 was never used for results.
RETARGET_VERSION = 3

DATA_DIR = Path(__file__).resolve().parents[1] / "data"
DEMO_DIR = DATA_DIR / "demos"
REFERENCE_DIR = DATA_DIR / "references"
REFINED_DIR = DATA_DIR / "references_refined"  # adadex.algos.refine ("version 3")


@dataclass(frozen=True)
class RetargetSettings:
    hand: HandSettings = field(default_factory=HandSettings)
    arm: ArmSettings = field(default_factory=ArmSettings)
    smooth: SmoothSettings = field(default_factory=SmoothSettings)
    wrist_offset: WristOffsetSettings = field(default_factory=WristOffsetSettings)
    # Project choice: the reference is resampled to this rate (4 frames per 20 Hz control step), so that
    # consecutive frames lie <= eps/2 apart in the trajectory-following distance (no islands of reward).
    out_fps: float = 80.0
    # Project choice: a human hand's soft pads flatten on the object, a rigid robot finger driven by a PD
    # grips only as hard as its joint target lies beyond the contact. From `squeeze_frames` demo frames
    # before the grasp frame on, the flexors of the contact digits (provenance "contact_fingers", else
    # all) close this much further (rad, capped at the joint limit) and hold it through the lift.
    squeeze: float = 0.4
    squeeze_frames: int = 20
    # Project choice: joint speed limits of the reference (rad/s), 80 % of the env's action bounds
    # (adadex.envs.agent ARM_DELTA = 0.05, HAND_DELTA = 0.10 rad per step at 20 Hz; a test keeps them in
    # step). Where the demo is faster, the reference follows it at this speed and catches up after, so a
    # robot can track every frame within its action interface. None: no limit.
    max_arm_speed: float | None = 0.8
    max_hand_speed: float | None = 1.6
    # Project choice: eps / 2 of the trajectory-following reward (a1 = 1, a2 = 0.03, eps = 0.04): where two
    # consecutive frames lie further apart, the reference is rebuilt at a higher rate (multiples of 20 Hz,
    # at most max_out_fps).
    max_frame_dist: float | None = 0.02
    max_out_fps: float = 200.0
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


def grasp_index(demo: HumanDemo, s: RetargetSettings) -> int:
    """Demo frame where the closure ends (provenance "grasp_frame"; else the frame before the object moves)."""
    T = demo.num_frames
    if "grasp_frame" in demo.provenance:
        return int(np.clip(int(demo.provenance["grasp_frame"]), 0, T - 1))
    disp = np.linalg.norm(demo.object_pose[:, :3] - demo.object_pose[0, :3], axis=-1)
    moving = np.nonzero(disp > s.pregrasp_move_threshold)[0]
    return int(max(0, moving[0] - 1)) if moving.size else T - 1


SQUEEZE_FLEXORS = {"thumb": 1, "index": 2, "middle": 3, "ring": 4, "little": 5, "pinky": 5}  # HAND_ACTUATED index


def has_grasp(demo: HumanDemo, s: RetargetSettings) -> bool:
    """A grasp demo: the provenance names a grasp frame, or the object rises. The wrist offset, the palm
    clearance and the squeeze apply only to those (a free-hand motion has no contacts to reach)."""
    lifted = float(np.max(demo.object_pose[:, 2] - demo.object_pose[0, 2])) > s.pregrasp_move_threshold
    return "grasp_frame" in demo.provenance or lifted


def closure_squeeze(demo: HumanDemo, k_grasp: int, s: RetargetSettings) -> np.ndarray:
    """[T, 6] additions to the actuated hand values: RetargetSettings.squeeze on the contact digits'
    flexors, ramped in (minimum jerk) over the squeeze_frames before the grasp frame, then held; zeros for
    a demo without a grasp (no provenance "grasp_frame" and an object that never rises)."""
    T = demo.num_frames
    out = np.zeros((T, 6))
    if s.squeeze <= 0 or not has_grasp(demo, s):
        return out  # no grasp in the demo (the object stays put): nothing to squeeze
    digits = demo.provenance.get("contact_fingers") or list(SQUEEZE_FLEXORS)
    cols = sorted({SQUEEZE_FLEXORS[d] for d in digits if d in SQUEEZE_FLEXORS})
    n = max(int(s.squeeze_frames), 1)
    u = np.clip((np.arange(T) - (k_grasp - n)) / n, 0.0, 1.0)
    out[:, cols] = (s.squeeze * u * u * u * (10 - 15 * u + 6 * u * u))[:, None]
    return out


def frame_gap(tips_rel: np.ndarray, a1: float = 1.0, a2: float = 0.03) -> float:
    """Largest trajectory-following distance (sum over the 5 fingertips of a1 |dp| + a2 angle) between
    consecutive frames of [T, 5, 7] object-frame fingertip poses."""
    if len(tips_rel) < 2:
        return 0.0
    dp = np.linalg.norm(np.diff(tips_rel[:, :, :3], axis=0), axis=-1)
    dots = np.abs(np.sum(tips_rel[1:, :, 3:] * tips_rel[:-1, :, 3:], axis=-1)).clip(0.0, 1.0)
    return float(np.max(np.sum(a1 * dp + a2 * 2.0 * np.arccos(dots), axis=-1)))


def rate_limit(q13: np.ndarray, fps: float, s: RetargetSettings) -> np.ndarray:
    """[T, 13] joints -> the same path with every frame-to-frame change clipped to the speed limits
    (a follower that moves toward each demo frame at most at max_*_speed; exact where the demo is slower)."""
    if s.max_arm_speed is None and s.max_hand_speed is None:
        return q13
    lim = np.concatenate([np.full(7, s.max_arm_speed or np.inf), np.full(6, s.max_hand_speed or np.inf)]) / fps
    out = q13.copy()
    for t in range(1, len(out)):
        out[t] = out[t - 1] + np.clip(q13[t] - out[t - 1], -lim, lim)
    return out


def _time_grid(T: int, fps_in: float, fps_out: float) -> tuple[np.ndarray, np.ndarray]:
    """Sample times of T frames at fps_in and of the same duration at fps_out (last time clamped)."""
    t_in = np.arange(T) / fps_in
    n_out = int(round((T - 1) * fps_out / fps_in)) + 1
    return t_in, np.minimum(np.arange(n_out) / fps_out, t_in[-1])


def _resample(x: np.ndarray, fps_in: float, fps_out: float) -> np.ndarray:
    """[T, ...] sampled at fps_in -> [T', ...] at fps_out over the same duration (cubic spline, natural ends)."""
    from scipy.interpolate import CubicSpline

    T = x.shape[0]
    t_in, t_out = _time_grid(T, fps_in, fps_out)
    n_out = len(t_out)
    return CubicSpline(t_in, x.reshape(T, -1), axis=0, bc_type="natural")(t_out).reshape((n_out,) + x.shape[1:])


def _resample_pose(pose: np.ndarray, fps_in: float, fps_out: float) -> np.ndarray:
    """[T, 7] (pos + quat wxyz) -> [T', 7]: linear positions, slerped rotations."""
    from scipy.spatial.transform import Rotation, Slerp

    t_in, t_out = _time_grid(pose.shape[0], fps_in, fps_out)
    pos = np.stack([np.interp(t_out, t_in, pose[:, i]) for i in range(3)], axis=1)
    rot = Slerp(t_in, Rotation.from_quat(pose[:, [4, 5, 6, 3]]))(t_out).as_quat()  # xyzw
    q = rot[:, [3, 0, 1, 2]]
    q = np.where(q[:, :1] < 0, -q, q)
    return np.concatenate([pos, q], axis=1)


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
    k_grasp = grasp_index(demo, s)

    # 0. per-demo hand placement: where the smaller robot hand must sit to reach the human contacts
    off_frames = np.arange(max(0, k_grasp - s.wrist_offset.frames_before_grasp), k_grasp + 1)
    grasp = has_grasp(demo, s)
    off_p, off_r = solve_wrist_offset(human_tips, demo.wrist, wrist_R, off_frames if grasp else off_frames[:0],
                                      s.hand, s.wrist_offset)
    if np.linalg.norm(off_p) > s.wrist_offset.max_offset:
        raise DemoError(f"demo {demo.name!r}: the robot hand would need a wrist offset of "
                        f"{1e3 * np.linalg.norm(off_p):.0f} mm (> {1e3 * s.wrist_offset.max_offset:.0f} mm) to reach the contacts")
    hs = replace(s.hand, base_offset=tuple(float(v) for v in off_p), base_rot_offset=tuple(float(v) for v in off_r))
    spec = object_spec_for(demo.object_id)
    obj_R_demo = matrix_from_quat_wxyz(demo.object_pose[:, 3:])
    k_pre_demo, k_how = pregrasp_index(demo, s)
    palm_shift_mm = [0.0, 0.0, 0.0]
    if s.wrist_offset.enabled and spec is not None and grasp:
        fr = np.arange(min(k_pre_demo, k_grasp), k_grasp + 1)
        p_o, R_o = wrist_to_base(demo.wrist[fr], wrist_R[fr], hs)
        shift = clear_palm(p_o, R_o, spec, obj_R_demo[fr], demo.object_pose[fr, :3], s.wrist_offset.palm_margin)
        off_p = off_p + np.mean(np.einsum("tji,j->ti", wrist_R[fr], shift), axis=0)
        palm_shift_mm = [round(float(v) * 1e3, 2) for v in shift]
        hs = replace(hs, base_offset=tuple(float(v) for v in off_p), wrist_pos_weight=s.wrist_offset.wrist_pos_weight,
                     wrist_rot_weight=s.wrist_offset.wrist_rot_weight)

    # 1. floating hand
    hand = retarget_hand(human_tips, demo.wrist, wrist_R, hs)
    # 2. arm IK to the floating base poses
    arm = solve_arm(hand.base_pos, hand.base_rot, s.arm)
    # 3. squeeze, minimum-jerk smoothing of the 13 actuated values, resampling to out_fps, re-clip, mimic rule
    # The squeeze goes into the joint targets (qpos) only. The fingertip poses the rewards compare with are
    # those of the unsqueezed closure: where a rigid finger commanded past the surface actually stops.
    q13_free = min_jerk_smooth(np.concatenate([arm.q, hand.actuated], axis=1), demo.fps, s.smooth)
    q13_demo = min_jerk_smooth(np.concatenate([arm.q, hand.actuated + closure_squeeze(demo, k_grasp, s)], axis=1),
                               demo.fps, s.smooth)
    base_q = np.stack([quat_wxyz_from_matrix(r) for r in hand.base_rot])
    lo_a, hi_a = hand_bounds()

    def joints_at(q13: np.ndarray, fps: float) -> np.ndarray:
        q13s = _resample(q13, demo.fps, fps)
        q13s[:, :7] = np.clip(q13s[:, :7], k.arm_lower, k.arm_upper)
        q13s[:, 7:] = np.clip(q13s[:, 7:], lo_a, hi_a)
        q13s = rate_limit(q13s, fps, s)
        return np.concatenate([q13s[:, :7], expand_hand(q13s[:, 7:])], axis=1)

    def frames_at(fps: float):
        """Resample, clip, rate-limit and FK the reference at `fps`."""
        qpos = joints_at(q13_demo, fps)
        q_tips = joints_at(q13_free, fps)
        n = qpos.shape[0]
        obj_pose = _resample_pose(demo.object_pose, demo.fps, fps)
        tips_h = _resample(human_tips, demo.fps, fps)
        base_des_pose = _resample_pose(np.concatenate([hand.base_pos, base_q], axis=1), demo.fps, fps)
        base_des, rot_des = base_des_pose[:, :3], matrix_from_quat_wxyz(base_des_pose[:, 3:])

        # 4. everything FK-based from the final (smoothed, resampled) joints
        obj_R = matrix_from_quat_wxyz(obj_pose[:, 3:])
        base_pose = np.empty((n, 7))
        tips_rel = np.empty((n, 5, 7))
        tip_err = np.empty((n, 5))
        ik_pos = np.empty(n)
        ik_rot = np.empty(n)
        for t in range(n):
            base, tips = k.fk(q_tips[t])
            base_pose[t] = se3_to_pose(base)
            ik_pos[t], ik_rot[t] = pose_error(base, pin.SE3(rot_des[t], base_des[t]))
            T_obj_inv = pin.SE3(obj_R[t], obj_pose[t, :3]).inverse()
            for i, tip in enumerate(tips):
                tips_rel[t, i] = se3_to_pose(T_obj_inv * tip)
                tip_err[t, i] = np.linalg.norm(tip.translation - tips_h[t, i])
        return qpos, obj_pose, tips_rel, tip_err, base_pose, ik_pos, ik_rot

    # 4. the densest needed rate: consecutive frames at most s.max_frame_dist apart (trajectory-following
    # distance with the paper's a1, a2), so the reward has no islands
    fps = float(s.out_fps) if s.out_fps else float(demo.fps)
    while True:
        qpos, obj_pose, tips_rel, tip_err, base_pose, ik_pos, ik_rot = frames_at(fps)
        n = qpos.shape[0]
        gap = frame_gap(tips_rel)
        if s.max_frame_dist is None or gap <= s.max_frame_dist or fps >= s.max_out_fps:
            break
        fps = min(float(np.ceil(fps * gap / s.max_frame_dist / 20.0) * 20.0), s.max_out_fps)
    k_pre = int(round(k_pre_demo * fps / demo.fps))
    palm_min = min((palm_clearance(hand.base_pos[f], hand.base_rot[f], spec, obj_R_demo[f], demo.object_pose[f, :3])[0]
                    for f in range(min(k_pre_demo, k_grasp), k_grasp + 1)), default=float("nan")) if spec else float("nan")
    k_close = int(round(k_grasp * fps / demo.fps))
    p_h, _ = wrist_to_base(demo.wrist, wrist_R, hs)

    def per_finger(frame: int) -> list[float]:
        return [round(float(v), 2) for v in 1e3 * tip_err[frame]]

    provenance = {
        "demo_name": demo.name,
        "demo_source": demo.provenance.get("source"),
        "demo_provenance": demo.provenance,
        "demo_sha256": demo_sha256,
        "settings": s.to_dict(),
        "settings_hash": s.digest(),
        "cache_key": None,
        "retarget_version": RETARGET_VERSION,
        "schedule": "realtime",
        "closure_index": k_close,
        "pregrasp_rule": k_how,
        "wrist_offset_mm": [round(float(v) * 1e3, 2) for v in off_p],
        "wrist_offset_deg": [round(float(np.degrees(v)), 2) for v in off_r],
        "palm_shift_mm": palm_shift_mm,
        "palm_clearance_min_mm": round(1e3 * palm_min, 2),
        "stats": {
            "frames": n,
            "demo_frames": T,
            "fingertip_err_mean_mm": float(1e3 * tip_err.mean()),
            "fingertip_err_max_mm": float(1e3 * tip_err.max()),
            "fingertip_err_per_finger_mm": [float(v) for v in 1e3 * tip_err.mean(axis=0)],
            "pregrasp_tip_err_per_finger_mm": per_finger(k_pre),
            "pregrasp_tip_err_sum_mm": float(1e3 * tip_err[k_pre].sum()),
            "closure_tip_err_per_finger_mm": per_finger(k_close),
            "closure_tip_err_sum_mm": float(1e3 * tip_err[k_close].sum()),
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
        object_pose=obj_pose,
        pregrasp_index=k_pre,
        fingertip_err=tip_err.mean(axis=1),
        ik_err_pos=ik_pos,
        ik_err_rot=ik_rot,
        fps=fps,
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


def stale_reason(reference_file: str | Path, demo_file: str | Path,
                 settings: RetargetSettings | None = None) -> str | None:
    """Why a cached kinematic reference no longer belongs to its demo (the demo or the retargeting settings
    changed since it was built: its cache key differs), or None while it is current."""
    reference_file, demo_file = Path(reference_file), Path(demo_file)
    if not demo_file.is_file():
        return None  # no demo to compare with (a reference given as a file of its own)
    key = cache_key(demo_file.read_bytes(), settings or RetargetSettings())
    try:
        held = RobotReference.load(reference_file).provenance.get("cache_key")
    except ReferenceError as e:
        return str(e)
    if held == key:
        return None
    return (f"reference {reference_file} was built from another version of demo {demo_file} or other retargeting "
            "settings (its cache key differs): rebuild it with `make references` (python -m adadex.retarget build-all)")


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


def load_kinematic_reference(name: str, settings: RetargetSettings | None = None) -> RobotReference:
    """A shipped demo's kinematic (retargeted, "version 2") reference, rebuilt if missing or stale."""
    dp = demo_path(name)
    if not dp.exists():
        raise ReferenceError(f"no demo named {name!r} (looked for {dp}); known: {demo_names()}")
    ref, _ = build_cached(dp, settings)
    return ref


def load_reference(name_or_path: str | Path, settings: RetargetSettings | None = None) -> RobotReference:
    """A shipped demo's name -> its shipped reference: the one refined in simulation
    (adadex/data/references_refined/, adadex.algos.refine) where there is one, else the kinematic one
    (rebuilt if missing or the demo changed). Explicit `settings` always give the kinematic reference of
    those settings. A path to a reference .npz -> that file. A refined file whose kinematic base has
    changed since it was refined is refused (one line naming the command that refreshes it)."""
    p = Path(name_or_path)
    if p.suffix == ".npz" or p.exists():
        return RobotReference.load(p)
    name = str(name_or_path)
    base = load_kinematic_reference(name, settings)
    refined = REFINED_DIR / f"{name}.npz"
    if settings is not None or not refined.exists():
        return base
    ref = RobotReference.load(refined)
    want = ref.provenance.get("refined", {}).get("base_reference_hash")
    if want != base.content_hash():
        raise ReferenceError(
            f"refined reference {refined} was made from kinematic reference {want}, but {name!r} now retargets to "
            f"{base.content_hash()}: refresh it with `python -m adadex.algos.refine {name}` (or delete the file)")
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
