"""Synthetic human grasp demonstrations: the project's offline stand-in for DexYCB.

A kinematic 21-keypoint right-hand skeleton (MANO joint order, adult-male bone lengths) approaches an
object along a minimum-jerk path with its fingers pre-shaped, closes them until the thumb and the contact
fingers press a few mm into the object's surface (as MANO fits of DexYCB grasps do), then lifts hand and
object together (the object moves rigidly with the hand). Everything is deterministic from the demo's seed; a small
capture jitter is added at the end. Every number here that the paper does not give is a project
choice (docs/demos.md); the outputs mark themselves `provenance["source"] == "synthetic"`.

The hand: adadex.demos.hand_skeleton (its frame is `HumanDemo`'s wrist convention).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from adadex.demos.hand_skeleton import HAND, HandModel, hand_keypoints, wrist_quat_from_keypoints
from adadex.demos.human_demo import FINGERTIP_KEYPOINTS, DemoError, HumanDemo
from adadex.geometry import (
    axis_angle_to_matrix_np,
    matrix_to_quat_np,
    quat_continuous_np,
    rot_z_np,
    rotvec_to_matrix_np,
    slerp_matrix_np,
)
from adadex.objects import OBJECTS, ObjectSpec, object_sdf, surface_normal, world_sdf  # noqa: F401  (re-exported)

GENERATOR = "adadex.demos.synthetic/2"  # /1: fingers stopped 4 mm short of the surface (pre-issue-14)
FPS = 30.0  # project choice: DexYCB's frame rate
LIFT_HEIGHT = 0.22  # m, object rise over the lift phase (success: 0.20 m)
CONTACT_OFFSET = 0.004  # m, finger-axis keypoints to surface where a free finger rests on it (skin pad)
# Project choice: the contact fingers' and the thumb's closest axis point ends this far inside the surface,
# as MANO fits of DexYCB grasps sit a few mm inside the object; it is what makes a grasp, not a touch.
CONTACT_DEPTH = 0.006  # m
# Project choice: the thumb's contact face must oppose the fingers': cos(angle between the surface normals)
# <= -THUMB_OPPOSITION (0.5: at least 120 degrees apart).
THUMB_OPPOSITION = 0.5
MAX_PENETRATION = 0.012  # m, the deepest any hand point may go into the object (before the capture jitter)
# Project choice: during the approach every finger-axis point keeps this far from the surface (a finger is
# ~1.5-2 cm thick, the Ability's links too), so the pre-shaped fingers do not brush the object on the way in.
APPROACH_CLEARANCE = 0.012  # m
ROUND_DECIMALS = 9  # stored values rounded to 1e-9 so files are byte-stable across CPUs/libms

def min_jerk(u: np.ndarray | float) -> np.ndarray:
    u = np.clip(np.asarray(u, dtype=np.float64), 0.0, 1.0)
    return u**3 * (10.0 - 15.0 * u + 6.0 * u * u)


# --------------------------------------------------------------------------------------------------
# object surfaces


def object_corners(spec: ObjectSpec) -> np.ndarray:
    h = np.asarray(spec.extents) / 2.0
    return np.array([[sx * h[0], sy * h[1], sz * h[2]] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])


# --------------------------------------------------------------------------------------------------
# demo specification


@dataclass(frozen=True)
class DemoSpec:
    name: str
    object_id: str
    seed: int
    grasp_type: str  # side_wrap | top_side_pinch | lying_upright
    obj_xy: tuple[float, float]
    obj_yaw_deg: float = 0.0
    lying: bool = False
    grasp_height: float = 0.0  # m above the object's centre (standing), along the object's z
    hand_yaw_deg: float = 0.0  # side_wrap: finger direction about world z, relative to the object yaw
    hand_pitch_deg: float = 0.0  # fingers tilted down by this much
    palm_gap: float = 0.03  # m between the palm centre and the surface at the grasp
    palm_point_x: float = 0.075  # m, where along the palm (from the wrist) the palm touches
    contact_fingers: tuple[str, ...] = ("thumb", "index", "middle", "ring", "little")
    profile: tuple[float, float] = (1.0, 1.0)
    thumb_phi: float = 0.2
    approach_normal: float = 0.06  # m the start wrist is backed off along the palm normal
    approach_from: tuple[float, float, float] = (-0.03, 0.0, 0.04)  # extra world offset of the start wrist
    start_rot_deg: float = 10.0  # start orientation differs by this much (about world z)
    preshape: float = 0.5  # fraction of the closure done during the approach (reduced until it clears)
    thumb_preshape: float = 1.0  # the thumb's share of it (0: the thumb stays open until the closure)
    description: str = ""


# Project choices: object placements within |x|, |y| <= 0.12 m of the origin and grasps reachable from
# the arm base at (-0.55, 0, 0). Two per object plus the three bleach selection skills.
DEMO_SPECS: dict[str, DemoSpec] = {
    s.name: s
    for s in (
        DemoSpec("mustard_pose1", "mustard", 101, "side_wrap", (0.00, 0.00), 0.0, grasp_height=0.0,
                 hand_yaw_deg=-20.0, palm_gap=0.005, description="wrap the mustard bottle at mid height from the robot side"),
        DemoSpec("mustard_pose2", "mustard", 102, "side_wrap", (0.06, -0.05), 30.0, grasp_height=0.035,
                 hand_yaw_deg=-55.0, hand_pitch_deg=10.0, description="wrap the turned mustard bottle high from the front-right"),
        DemoSpec("bleach_pose1", "bleach", 201, "side_wrap", (0.02, 0.04), 0.0, grasp_height=-0.03,
                 hand_yaw_deg=-35.0, palm_gap=0.012, description="wrap the bleach bottle below mid height"),
        DemoSpec("bleach_pose2", "bleach", 202, "side_wrap", (-0.03, -0.06), -30.0, grasp_height=0.04,
                 hand_yaw_deg=-40.0, hand_pitch_deg=8.0, approach_from=(0.0, -0.04, 0.05), description="wrap the turned bleach bottle above mid height"),
        DemoSpec("cracker_pose1", "cracker", 301, "top_side_pinch", (0.03, 0.00), 0.0, hand_pitch_deg=30.0,
                 contact_fingers=("thumb", "index", "middle"), profile=(0.8, 0.9), thumb_phi=0.0,
                 palm_gap=0.025, description="pinch the cracker box across its thickness over the top edge"),
        DemoSpec("cracker_pose2", "cracker", 302, "side_wrap", (-0.02, 0.05), 15.0, grasp_height=0.02,
                 hand_yaw_deg=0.0, description="grasp the cracker box's narrow side, fingers round the front"),
        DemoSpec("sugar_pose1", "sugar", 401, "top_side_pinch", (0.00, 0.03), 0.0, hand_pitch_deg=30.0,
                 contact_fingers=("thumb", "index", "middle"), profile=(0.8, 0.9), thumb_phi=0.9,
                 palm_gap=0.015, palm_point_x=0.06, description="pinch the sugar box across its thickness over the top edge"),
        DemoSpec("sugar_pose2", "sugar", 402, "side_wrap", (0.05, -0.04), -20.0, grasp_height=0.0,
                 hand_yaw_deg=0.0, description="grasp the turned sugar box's narrow side"),
        DemoSpec("bleach_bottom", "bleach", 501, "side_wrap", (0.00, 0.00), 0.0, grasp_height=-0.065,
                 hand_yaw_deg=-25.0, description="grasp the bottom of a standing bleach bottle and lift it"),
        DemoSpec("bleach_upper_middle", "bleach", 502, "side_wrap", (0.00, 0.00), 0.0, grasp_height=0.045,
                 hand_yaw_deg=-25.0, description="grasp the upper middle of a standing bleach bottle and lift it"),
        DemoSpec("bleach_lying", "bleach", 503, "lying_upright", (0.02, 0.00), 0.0, lying=True,
                 thumb_phi=0.3,
                 description="grasp a lying bleach bottle from above, rotate it upright and lift it"),
    )
}
DEMO_NAMES: tuple[str, ...] = tuple(DEMO_SPECS)

# frame counts per phase at 30 fps (project choice): approach, closure, hold, lift, final hold; 4.0 s in
# all = the 80-step episode at 20 Hz, so a robot replaying the demo in real time moves at human speed
# and stays inside the action bounds (measured: make bench BENCH=replay, max_delta_over_bound).
PHASES = (40, 24, 4, 48, 4)


# --------------------------------------------------------------------------------------------------
# grasp construction


def _frame_from(x: np.ndarray, z_hint: np.ndarray) -> np.ndarray:
    x = x / np.linalg.norm(x)
    y = np.cross(z_hint, x)
    y = y / np.linalg.norm(y)
    z = np.cross(x, y)
    return np.stack([x, y, z], axis=-1)


def _object_initial_pose(spec: DemoSpec, obj: ObjectSpec) -> tuple[np.ndarray, np.ndarray]:
    yaw = rot_z_np(np.deg2rad(spec.obj_yaw_deg))
    if spec.lying:
        # lying on its largest face: object x up, object z (the cap) toward world +y, object y along +x
        base = np.stack([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]], axis=-1)
        rot = yaw @ base
        z = obj.extents[0] / 2.0
    else:
        rot = yaw
        z = obj.extents[2] / 2.0
    return rot, np.array([spec.obj_xy[0], spec.obj_xy[1], z])


def _hand_rotation(spec: DemoSpec, obj_rot: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Hand rotation (world) and the direction from which the palm closes in (the palm normal)."""
    yaw = rot_z_np(np.deg2rad(spec.obj_yaw_deg))
    pitch = np.deg2rad(spec.hand_pitch_deg)
    if spec.grasp_type == "side_wrap":
        psi = np.deg2rad(spec.hand_yaw_deg)
        x = yaw @ np.array([np.cos(pitch) * np.cos(psi), np.cos(pitch) * np.sin(psi), -np.sin(pitch)])
        return _frame_from(x, np.array([0.0, 0.0, 1.0])), x
    if spec.grasp_type in ("top_side_pinch", "lying_upright"):
        x = yaw @ np.array([np.cos(pitch), 0.0, -np.sin(pitch)])
        return _frame_from(x, yaw @ np.array([0.0, 1.0, 0.0])), x
    raise DemoError(f"unknown grasp type {spec.grasp_type!r}")


def _bisect(f, lo: float, hi: float, iters: int = 60) -> float:
    flo = f(lo)
    for _ in range(iters):
        mid = 0.5 * (lo + hi)
        fm = f(mid)
        if (fm > 0) == (flo > 0):
            lo, flo = mid, fm
        else:
            hi = mid
    return 0.5 * (lo + hi)


def _first_root(f, lo: float, hi: float, steps: int = 80) -> float | None:
    """Smallest s in [lo, hi] where f changes sign from positive to non-positive."""
    grid = np.linspace(lo, hi, steps + 1)
    prev = grid[0]
    if f(prev) <= 0:
        return None
    for s in grid[1:]:
        if f(s) <= 0:
            return _bisect(f, prev, s)
        prev = s
    return None


@dataclass
class Grasp:
    rot: np.ndarray
    wrist: np.ndarray
    finger_s: np.ndarray
    thumb_phi: float
    thumb_s: float
    thumb_opposes: bool = True  # the thumb presses on a face opposite the contact fingers'


OPEN_S = 0.04  # finger closure of the open hand at the pre-grasp
OPEN_THUMB = (0.1, 0.0)  # thumb opposition, closure at the pre-grasp


def _solve_grasp(spec: DemoSpec, obj: ObjectSpec, obj_rot: np.ndarray, obj_pos: np.ndarray,
                 opposition: bool = True) -> Grasp:
    rot, _ = _hand_rotation(spec, obj_rot)
    y = rot[:, 1]
    if spec.grasp_type == "side_wrap":
        centre = obj_pos + obj_rot @ np.array([0.0, 0.0, spec.grasp_height])
    elif spec.grasp_type == "top_side_pinch":
        centre = obj_pos + obj_rot @ np.array([0.0, 0.0, obj.extents[2] / 2.0])
    else:
        centre = obj_pos.copy()
    palm_local = np.array([spec.palm_point_x, 0.0, 0.0])

    def palm_sd(d: float) -> float:
        return float(world_sdf(obj, obj_rot, obj_pos, centre - d * y)) - spec.palm_gap

    d = _bisect(palm_sd, 0.0, 0.4)
    wrist = centre - d * y - rot @ palm_local

    def tip_sd(idx: int, fs, phi, ts, offset: float) -> float:
        """Closest approach of the finger chain ending at keypoint idx (joints and bone midpoints), minus offset."""
        kp = hand_keypoints(rot, wrist, fs, phi, ts, spec.profile)
        chain = kp[idx - 2 : idx + 1]
        pts = np.concatenate([chain, 0.5 * (chain[1:] + chain[:-1])])
        return float(np.min(world_sdf(obj, obj_rot, obj_pos, pts))) - offset

    finger_s = np.full(4, OPEN_S)
    for i, f in enumerate(HandModel.FINGERS):
        def g(s, i=i, target=-CONTACT_DEPTH):
            fs = finger_s.copy()
            fs[i] = s
            return tip_sd(FINGERTIP_KEYPOINTS[1 + i], fs, OPEN_THUMB[0], OPEN_THUMB[1], target)

        if f in spec.contact_fingers:  # close until it presses CONTACT_DEPTH into the surface
            root = _first_root(g, OPEN_S, 1.0)
            if root is None:
                raise DemoError(f"demo {spec.name!r}: the {f} finger cannot reach the object surface")
        else:  # a free finger curls in as far as it can while it stays clear of the object (tucked away)
            root = OPEN_S
            for s_ in np.linspace(OPEN_S, 1.0, 49):
                if g(s_, target=APPROACH_CLEARANCE) < 0:
                    break
                root = float(s_)
        finger_s[i] = root
    # thumb: grid over (opposition, closure); keep poses whose chain goes no deeper than the contact depth,
    # whose tip presses on a face that opposes the contact fingers' faces (surface normals at least
    # THUMB_OPPOSITION apart: a thumb on the top of a box pushes it down instead of squeezing it), and take
    # the one whose tip lands closest to the contact depth (ties: nearest the preferred opposition)
    depth = -CONTACT_DEPTH
    kp_f = hand_keypoints(rot, wrist, finger_s, OPEN_THUMB[0], OPEN_THUMB[1], spec.profile)
    contact_tips = [FINGERTIP_KEYPOINTS[1 + i] for i, f in enumerate(HandModel.FINGERS) if f in spec.contact_fingers]
    n_fingers = np.mean([surface_normal(obj, obj_rot, obj_pos, kp_f[j]) for j in contact_tips], axis=0)
    n_fingers = n_fingers / max(float(np.linalg.norm(n_fingers)), 1e-9)
    best, best_side, best_any = None, None, None
    up = obj_rot[:, 2]
    for phi in np.linspace(0.0, 1.0, 21):
        for ts in np.linspace(0.0, 1.0, 41):
            kp = hand_keypoints(rot, wrist, finger_s, phi, ts, spec.profile)
            chain = kp[1:5]
            pts = np.concatenate([chain, 0.5 * (chain[1:] + chain[:-1])])
            sd = world_sdf(obj, obj_rot, obj_pos, pts)
            if np.min(sd) < depth - 0.001 or abs(float(sd[3]) - depth) > 0.004:
                continue
            score = abs(float(sd[3]) - depth) + 0.002 * abs(phi - spec.thumb_phi)
            cand = (score, float(phi), float(ts), float(sd[3]))
            best_any = cand if best_any is None or score < best_any[0] else best_any
            n_t = surface_normal(obj, obj_rot, obj_pos, kp[4])
            if abs(float(n_t @ up)) <= 0.5:  # a side face: a thumb on top pushes the object down
                best_side = cand if best_side is None or score < best_side[0] else best_side
            if float(n_t @ n_fingers) <= -THUMB_OPPOSITION:
                best = cand if best is None or score < best[0] else best
    opposes = best is not None and opposition
    # no opposing face in reach: the nearest contact on a side face, else the nearest at all (recorded)
    best = best if opposes else (best_side or best_any)
    if best is None:
        raise DemoError(f"demo {spec.name!r}: the thumb cannot reach the object surface")
    thumb = (best[1], best[2])
    return Grasp(rot, wrist, finger_s, thumb[0], thumb[1], opposes)


# --------------------------------------------------------------------------------------------------
# generation


# Project choice: in the closure every digit reaches the surface at this fraction of it, then presses in, so
# the object is squeezed from all sides at once instead of being pushed away by the first finger to arrive.
TOUCH_AT = 0.6


def _first_touch(grid: np.ndarray, sd) -> float:
    """First progress value whose closest approach is within the skin offset (1.0: never)."""
    hit = np.nonzero(np.asarray(sd) <= CONTACT_OFFSET)[0]
    return float(grid[hit[0]]) if hit.size else 1.0


def _synced(u: float, touch: float) -> float:
    """Digit progress for overall closure progress u: reaches `touch` (its first contact) at u = TOUCH_AT."""
    if touch <= 0.0 or touch >= 1.0:
        return u
    if u <= TOUCH_AT:
        return touch * u / TOUCH_AT
    return touch + (1.0 - touch) * (u - TOUCH_AT) / (1.0 - TOUCH_AT)


def _trajectory(spec: DemoSpec, obj: ObjectSpec, grasp: Grasp, obj_rot0, obj_pos0, preshape: float,
                thumb_preshape: float, thumb_lead: float = 0.0):
    """Noise-free keypoints [T, 21, 3], object rotations [T, 3, 3] and positions [T, 3] of the demo."""
    n_app, n_close, n_hold, n_lift, n_end = PHASES
    t_total = sum(PHASES)
    side = np.asarray(spec.approach_from)  # extra start offset (world), fades out before the palm normal part
    start_rot = rot_z_np(np.deg2rad(spec.start_rot_deg)) @ grasp.rot
    # pre-shape at the end of the approach: a fraction of the way from the open hand to the grasp
    pre_fs = OPEN_S + preshape * (grasp.finger_s - OPEN_S)
    pre_phi = OPEN_THUMB[0] + thumb_preshape * (grasp.thumb_phi - OPEN_THUMB[0])
    pre_ts = OPEN_THUMB[1] + thumb_preshape * (grasp.thumb_s - OPEN_THUMB[1])

    def finger_at(i: int, v: float) -> float:
        return float(pre_fs[i] + v * (grasp.finger_s[i] - pre_fs[i]))

    def thumb_at(v: float) -> tuple[float, float]:
        """Thumb (opposition, flexion) at closure progress v; thumb_lead > 0: the opposition runs ahead of
        the flexion (the thumb swings round before it closes), < 0 the other way round; 0: together."""
        if thumb_lead > 0:
            u_phi, u_ts = min_jerk(v / (1.0 - thumb_lead)), min_jerk((v - thumb_lead) / (1.0 - thumb_lead))
        else:
            u_phi, u_ts = min_jerk((v + thumb_lead) / (1.0 + thumb_lead)), min_jerk(v / (1.0 + thumb_lead))
        return (float(pre_phi + u_phi * (grasp.thumb_phi - pre_phi)), float(pre_ts + u_ts * (grasp.thumb_s - pre_ts)))

    def chain_sd(idx: int, fs, phi: float, ts: float) -> float:
        digit = 4 if idx == FINGERTIP_KEYPOINTS[0] else FINGERTIP_KEYPOINTS.index(idx) - 1
        kp = hand_keypoints(grasp.rot, grasp.wrist, fs, phi, ts, spec.profile, only=digit)
        chain = kp[idx - 2 : idx + 1] if idx != FINGERTIP_KEYPOINTS[0] else kp[1:5]
        pts = np.concatenate([chain, 0.5 * (chain[1:] + chain[:-1])])
        return float(np.min(world_sdf(obj, obj_rot0, obj_pos0, pts)))

    # closure progress at which each digit (index..little, thumb) first touches the surface
    grid = np.linspace(0.0, 1.0, 101)
    touch = []
    for i in range(4):
        sd = [chain_sd(FINGERTIP_KEYPOINTS[1 + i], [finger_at(j, v if j == i else 0.0) for j in range(4)], pre_phi, pre_ts)
              for v in grid]
        touch.append(_first_touch(grid, sd))
    touch.append(_first_touch(grid, [chain_sd(FINGERTIP_KEYPOINTS[0], pre_fs, *thumb_at(v)) for v in grid]))

    if spec.lying:  # rotate upright about world x (cap +y -> up) while lifting
        obj_rot_end = axis_angle_to_matrix_np((1.0, 0.0, 0.0), np.pi / 2.0) @ obj_rot0
    else:
        obj_rot_end = obj_rot0
    obj_pos_end = obj_pos0 + np.array([0.0, 0.0, LIFT_HEIGHT])
    hand_in_obj_rot = obj_rot0.T @ grasp.rot
    hand_in_obj_pos = obj_rot0.T @ (grasp.wrist - obj_pos0)

    kps = np.zeros((t_total, 21, 3))
    obj_rot = np.zeros((t_total, 3, 3))
    obj_pos = np.zeros((t_total, 3))
    for t in range(t_total):
        if t < n_app:  # approach: the last part runs along the palm normal; fingers pre-shape on the way
            v = t / (n_app - 1)
            u = float(min_jerk(v))
            uf = float(min_jerk(min(1.0, 1.3 * v)))
            rot = slerp_matrix_np(start_rot, grasp.rot, uf)
            wrist = grasp.wrist - (1.0 - u) * spec.approach_normal * grasp.rot[:, 1] + (1.0 - u) ** 2 * side
            fs = 0.25 + uf * (pre_fs - 0.25)
            phi, ts = 0.1 + uf * (pre_phi - 0.1), 0.15 + uf * (pre_ts - 0.15)
            o_r, o_p = obj_rot0, obj_pos0
        elif t < n_app + n_close:  # closure: from the pre-shape into the surface, every digit touching at once
            u = float(min_jerk((t - n_app + 1) / n_close))
            rot, wrist = grasp.rot, grasp.wrist
            fs = np.array([finger_at(i, _synced(u, touch[i])) for i in range(4)])
            phi, ts = thumb_at(_synced(u, touch[4]))
            o_r, o_p = obj_rot0, obj_pos0
        else:  # hold, then lift: the object moves rigidly with the hand
            k = t - (n_app + n_close + n_hold)
            u = float(min_jerk(k / (n_lift - 1))) if k >= 0 else 0.0
            u_rot = float(min_jerk((k / (n_lift - 1) - 0.25) / 0.75)) if k >= 0 else 0.0  # tilt after clearing
            o_p = obj_pos0 + u * (obj_pos_end - obj_pos0)
            o_r = slerp_matrix_np(obj_rot0, obj_rot_end, u_rot)
            rot = o_r @ hand_in_obj_rot
            wrist = o_p + o_r @ hand_in_obj_pos
            fs, phi, ts = grasp.finger_s, grasp.thumb_phi, grasp.thumb_s
        kps[t] = hand_keypoints(rot, wrist, fs, phi, ts, spec.profile)
        obj_rot[t], obj_pos[t] = o_r, o_p
    return kps, obj_rot, obj_pos


def _clear_path(spec: DemoSpec, obj: ObjectSpec, grasp: Grasp, obj_rot0, obj_pos0):
    """The first trajectory that passes _sanity_check: (kps, obj_rot, obj_pos, preshape, thumb_preshape,
    thumb_lead, approach_clearance); DemoError (the last failure) when none does."""
    n_app = PHASES[0]
    # the first clear path: the thumb as open as it can stay (its closure must not sweep through the
    # object), then the largest finger pre-shape (steps of 0.1 below spec.preshape)
    preshape, err = None, None
    # thumb_preshape scales the thumb's share of the pre-shape (1: thumb and fingers close in step, so the
    # contacts arrive together and the object is squeezed, not pushed away by the first finger)
    # (a tight pinch may not clear by the full APPROACH_CLEARANCE: then by half of it, then by 0)
    options = [(c, lam_t, lead) for c in (APPROACH_CLEARANCE, APPROACH_CLEARANCE / 2, 0.0)
               for lam_t in (spec.thumb_preshape, 0.0) for lead in (0.0, 0.5, -0.5, 0.8, -0.8)]
    for clearance, lam_t, lead in options:
        for lam in np.round(np.arange(spec.preshape, -1e-9, -0.1), 6):
            kps, obj_rot, obj_pos = _trajectory(spec, obj, grasp, obj_rot0, obj_pos0, float(lam), float(lam_t) * float(lam), lead)
            try:
                _sanity_check(spec, obj, kps, obj_rot, obj_pos, n_app, clearance)
            except DemoError as e:
                err = e
                continue
            preshape, thumb_preshape, thumb_lead, approach_clearance = float(lam), float(lam_t) * float(lam), lead, clearance
            break
        if preshape is not None:
            break
    if preshape is None:
        raise err
    return kps, obj_rot, obj_pos, preshape, thumb_preshape, thumb_lead, approach_clearance


def generate_demo(name: str) -> HumanDemo:
    """Build the named synthetic demo (deterministic)."""
    if name not in DEMO_SPECS:
        raise DemoError(f"unknown synthetic demo {name!r}; known: {', '.join(DEMO_NAMES)}")
    spec = DEMO_SPECS[name]
    obj = OBJECTS[spec.object_id]
    rng = np.random.default_rng(spec.seed)
    obj_rot0, obj_pos0 = _object_initial_pose(spec, obj)
    n_app, n_close, n_hold, n_lift, n_end = PHASES
    t_total = sum(PHASES)
    grasp = None
    try:
        grasp = _solve_grasp(spec, obj, obj_rot0, obj_pos0)
        found = _clear_path(spec, obj, grasp, obj_rot0, obj_pos0)
    except DemoError:
        if grasp is None or not grasp.thumb_opposes:
            raise
        # the opposing thumb has no clear path: the nearest contact instead (recorded as thumb_opposes=False)
        grasp = _solve_grasp(spec, obj, obj_rot0, obj_pos0, opposition=False)
        found = _clear_path(spec, obj, grasp, obj_rot0, obj_pos0)
    kps, obj_rot, obj_pos, preshape, thumb_preshape, thumb_lead, approach_clearance = found

    # capture jitter (project choice): rigid hand ~0.6 mm / 0.25 deg, per keypoint ~0.4 mm, object
    # ~0.4 mm / 0.2 deg; Gaussian, clipped at 2.5 sigma.
    def clipped(sigma: float, shape) -> np.ndarray:
        return np.clip(rng.normal(0.0, sigma, shape), -2.5 * sigma, 2.5 * sigma)

    hand_dt = clipped(0.0006, (t_total, 3))
    hand_dr = clipped(np.deg2rad(0.25) / np.sqrt(3), (t_total, 3))
    kp_noise = clipped(0.0004, (t_total, 21, 3))
    obj_dt = clipped(0.0004, (t_total, 3))
    obj_dr = clipped(np.deg2rad(0.2) / np.sqrt(3), (t_total, 3))
    for t in range(t_total):
        c = kps[t, 0]
        kps[t] = (kps[t] - c) @ rotvec_to_matrix_np(hand_dr[t]).T + c + hand_dt[t] + kp_noise[t]
        obj_rot[t] = rotvec_to_matrix_np(obj_dr[t]) @ obj_rot[t]
        obj_pos[t] = obj_pos[t] + obj_dt[t]

    kps = np.round(kps, ROUND_DECIMALS)
    wrist_quat = np.round(wrist_quat_from_keypoints(kps), ROUND_DECIMALS)
    obj_quat = quat_continuous_np(matrix_to_quat_np(obj_rot))
    object_pose = np.round(np.concatenate([obj_pos, obj_quat], axis=1), ROUND_DECIMALS)
    provenance: dict[str, Any] = {
        "source": "synthetic",
        "generator": GENERATOR,
        "seed": spec.seed,
        "grasp_type": spec.grasp_type,
        "description": spec.description,
        "pregrasp_frame": n_app - 1,
        "grasp_frame": n_app + n_close - 1,
        "lift_start_frame": n_app + n_close + n_hold,
        "contact_fingers": list(spec.contact_fingers),
        "lying": spec.lying,
        "lift_height": LIFT_HEIGHT,
        "contact_offset": CONTACT_OFFSET,
        "contact_depth": CONTACT_DEPTH,
        "preshape": preshape,
        "thumb_preshape": thumb_preshape,
        "thumb_lead": thumb_lead,
        "approach_clearance": approach_clearance,
        "thumb_opposes": grasp.thumb_opposes,
        "hand_model": "adult-male 21-keypoint skeleton, hand length 0.195 m",
    }
    return HumanDemo(name=name, object_id=spec.object_id, keypoints=kps, wrist_quat=wrist_quat,
                     object_pose=object_pose, fps=FPS, provenance=provenance)


def _sanity_check(spec: DemoSpec, obj: ObjectSpec, kps, obj_rot, obj_pos, n_app: int,
                  approach_clearance: float = 0.0) -> None:
    """Fail loudly if a spec puts the hand through the object or the table (noise-free trajectory)."""
    where = f"synthetic demo {spec.name!r}"
    pairs = HAND.bone_pairs()
    mids = 0.5 * (kps[:, [a for a, _ in pairs]] + kps[:, [b for _, b in pairs]])
    pts = np.concatenate([kps, mids], axis=1)
    start_clear = float(np.min(world_sdf(obj, obj_rot[0], obj_pos[0], pts[0])))
    for t in range(len(kps)):
        sd = world_sdf(obj, obj_rot[t], obj_pos[t], pts[t])
        limit = min(approach_clearance, start_clear) if t < n_app else -MAX_PENETRATION
        if np.min(sd) < limit:
            j = int(np.argmin(sd))
            raise DemoError(f"{where}: hand point {j} is {np.min(sd) * 1000:.1f} mm from the object surface at frame {t} "
                            f"(allowed: >= {limit * 1000:.1f} mm)")
        corners = obj_pos[t] + object_corners(obj) @ obj_rot[t].T
        if np.min(corners[:, 2]) < -1e-6:
            raise DemoError(f"{where}: object goes below the table at frame {t}")
    if np.min(pts[..., 2]) < 0.003:
        raise DemoError(f"{where}: hand goes below the table (z = {np.min(pts[..., 2]):.3f})")
