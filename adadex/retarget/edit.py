"""Edits of a `RobotReference` in task space, re-solved with the arm IK (docs/beyond_paper.md).

Two uses, both beyond the paper:
- `edit_reference`: a grasp correction applied to the whole reference from its pre-grasp on (the hand
  base moved toward / beside / above the object, the finger flexors closed further). The retargeted
  closure of a human demo stops at the object's surface, so tracking it gives no grip force; a few
  millimetres closer and a squeeze turn it into a grasp. `adadex.algos.edit_search` picks the edit.
- `transform_reference`: the object-centric reference. The whole hand trajectory moves rigidly with the
  object's initial pose (planar shift + yaw about the object's centre), so a curriculum's pose noise
  does not leave the reference grasping empty air.

Both keep the hand joints (plus the squeeze), re-solve the 7 arm joints frame by frame (CLIK warm started
from the reference's own arm joints) and recompute every FK-derived field, so rewards built on the
edited reference (fingertips in the object frame) stay consistent with its joints.
"""

from __future__ import annotations

from collections import OrderedDict
from dataclasses import asdict, dataclass, replace

import numpy as np
import pinocchio as pin

from adadex.geometry import quat_to_matrix_np
from adadex.retarget.arm import ArmSettings, clik, pose_error
from adadex.retarget.kinematics import hand_bounds, pose_to_se3, robot_kinematics, se3_to_pose
from adadex.retarget.reference import RobotReference
from adadex.robot import FINGER_Q1_CAP, expand_hand

# Warm-started per-frame IK: small task-space changes converge in a handful of iterations.
EDIT_IK = ArmSettings(max_iters=40, nullspace_gain=0.0)
SQUEEZE_JOINTS = (1, 2, 3, 4, 5)  # HAND_ACTUATED indices closed by `squeeze`: thumb flexor + 4 finger flexors


@dataclass(frozen=True)
class ReferenceEdit:
    """A grasp correction (project's parametrisation). Offsets in the *approach frame*: x = the horizontal
    direction from the hand base to the object at the pre-grasp frame, z = world up, y = z cross x."""

    approach: float = 0.0  # m, toward the object
    lateral: float = 0.0  # m, sideways
    height: float = 0.0  # m, up
    squeeze: float = 0.0  # rad added to the thumb + finger flexors after the pre-grasp (capped)
    extra_lift: float = 0.0  # m: the hand rises this much more by the last frame (fades in after the squeeze)
    # rad: the whole hand trajectory (every frame's hand-base target, after the offsets) turned about the vertical
    # axis through the object's initial centre: the grasp taken from another side of the object. Varied by the
    # edit policy only (edit_policy.grasp_yaw_range), not by the CEM search (EDIT_FIELDS)
    grasp_yaw: float = 0.0
    ramp: int = 8  # frames: the offset fades in over the `ramp` frames up to the pre-grasp, the squeeze after it

    def as_dict(self) -> dict:
        return asdict(self)

    @property
    def is_identity(self) -> bool:
        return not any((self.approach, self.lateral, self.height, self.squeeze, self.extra_lift, self.grasp_yaw))


# the fields an edit search / policy varies, in order (adadex.config.EDIT_PARAMS is the same tuple; a test checks)
EDIT_FIELDS = ("approach", "lateral", "height", "squeeze", "extra_lift")
GRASP_YAW = "grasp_yaw"  # the edit policy's optional sixth field (after EDIT_FIELDS)


def _smooth_step(u: np.ndarray) -> np.ndarray:
    u = np.clip(u, 0.0, 1.0)
    return u * u * u * (10 - 15 * u + 6 * u * u)  # minimum-jerk profile


def approach_frame(ref: RobotReference) -> np.ndarray:
    """[3, 3] columns x (hand base -> object, horizontal), y, z (world up) at the pre-grasp frame."""
    k = ref.pregrasp_index
    d = ref.object_pose[k, :3] - ref.hand_base_pose[k, :3]
    d[2] = 0.0
    n = np.linalg.norm(d)
    x = d / n if n > 1e-6 else np.array([1.0, 0.0, 0.0])
    z = np.array([0.0, 0.0, 1.0])
    return np.stack([x, np.cross(z, x), z], axis=1)


def _resolve(ref: RobotReference, base_targets: list[pin.SE3], hand13: np.ndarray, object_pose: np.ndarray,
             name: str, provenance: dict) -> RobotReference:
    """IK of the arm to `base_targets` (warm started from ref's arm joints), FK of every derived field."""
    k = robot_kinematics()
    T = ref.num_frames
    arm = np.empty((T, 7))
    q = ref.qpos[0, :7].copy()
    for t in range(T):
        q, _, _, _ = clik(base_targets[t], ref.qpos[t, :7] if t == 0 else q, EDIT_IK, EDIT_IK.max_iters_first if t == 0 else EDIT_IK.max_iters)
        arm[t] = q
    lo, hi = hand_bounds()
    hand = np.clip(hand13, lo, hi)
    qpos = np.concatenate([arm, expand_hand(hand)], axis=1)
    base_pose = np.empty((T, 7))
    tips_rel = np.empty((T, 5, 7))
    ik_pos, ik_rot = np.empty(T), np.empty(T)
    corr = _tip_corrections(ref)
    for t in range(T):
        base, tips = k.fk(qpos[t])
        base_pose[t] = se3_to_pose(base)
        ik_pos[t], ik_rot[t] = pose_error(base, base_targets[t])
        inv = pose_to_se3(object_pose[t]).inverse()
        for i, tip in enumerate(tips):
            tips_rel[t, i] = se3_to_pose(inv * (tip if corr is None else tip * corr[t][i]))
    return replace(
        ref, name=name, qpos=qpos, fingertip_rel_obj=tips_rel, hand_base_pose=base_pose,
        object_pose=object_pose, ik_err_pos=ik_pos, ik_err_rot=ik_rot, provenance=provenance,
    )


_CORRECTIONS: OrderedDict[str, list[list[pin.SE3]] | None] = OrderedDict()  # content hash -> corrections
_CORRECTIONS_KEPT = 8


def _tip_corrections(ref: RobotReference) -> list[list[pin.SE3]] | None:
    """Per frame and finger, the stored fingertip pose relative to FK of the stored joints (None when they
    agree, as in version-1 references). Version-2 references keep the closure squeeze in the joints but
    the fingertips of the unsqueezed closure (adadex.retarget.build); an edit keeps that relation.
    Kept for the last few references by content hash: a search edits the same reference many times, and this
    was half of each edit's time (docs/edit_policy_plan.md). The SE3s are only read."""
    key = ref.content_hash()
    if key in _CORRECTIONS:
        _CORRECTIONS.move_to_end(key)
        return _CORRECTIONS[key]
    out = _compute_tip_corrections(ref)
    _CORRECTIONS[key] = out
    while len(_CORRECTIONS) > _CORRECTIONS_KEPT:
        _CORRECTIONS.popitem(last=False)
    return out


_BASES: OrderedDict[str, list[pin.SE3]] = OrderedDict()  # content hash -> commanded hand-base poses


def commanded_bases(ref: RobotReference) -> list[pin.SE3]:
    """Per frame, the hand base where the reference's joint commands put it (FK of qpos). An edit or a move
    starts from these, not from `hand_base_pose`: a refined (version-3) reference records there the replay's
    hand, which lags behind its commands and stops where the object or table blocks them (19-87 mm away at
    its farthest over the 9 refined files), and re-solving the arm toward it would change
    the commands that were shown to grasp. For version 1 / 2 references both agree (FK of their own IK).
    Kept per content hash, as `_tip_corrections`."""
    key = ref.content_hash()
    if key not in _BASES:
        k = robot_kinematics()
        _BASES[key] = [k.fk(ref.qpos[t])[0] for t in range(ref.num_frames)]
        while len(_BASES) > _CORRECTIONS_KEPT:
            _BASES.popitem(last=False)
    _BASES.move_to_end(key)
    return _BASES[key]


def _compute_tip_corrections(ref: RobotReference) -> list[list[pin.SE3]] | None:
    k = robot_kinematics()
    out, worst = [], 0.0
    for t in range(ref.num_frames):
        _, tips = k.fk(ref.qpos[t])
        obj = pose_to_se3(ref.object_pose[t])
        row = []
        for i, tip in enumerate(tips):
            c = tip.inverse() * (obj * pose_to_se3(ref.fingertip_rel_obj[t, i]))
            worst = max(worst, float(np.linalg.norm(c.translation)))
            row.append(c)
        out.append(row)
    return out if worst > 1e-6 else None


def _edit_targets(ref: RobotReference, edit: ReferenceEdit) -> tuple[list[pin.SE3], np.ndarray]:
    """(hand-base targets per frame, hand joints [T, 6]) of `ref` with `edit` applied (before the arm IK)."""
    T, pre = ref.num_frames, ref.pregrasp_index
    frames = np.arange(T)
    ramp = max(int(edit.ramp), 1)
    w_pos = _smooth_step((frames - (pre - ramp)) / ramp)  # 0 before the ramp, 1 from the pre-grasp on
    w_sq = _smooth_step((frames - pre) / ramp)  # the squeeze starts at the pre-grasp
    lift_start = min(pre + ramp, T - 1)
    w_lift = _smooth_step((frames - lift_start) / max(T - 1 - lift_start, 1))  # after the squeeze, to the end
    offset = approach_frame(ref) @ np.array([edit.approach, edit.lateral, edit.height])
    up = np.array([0.0, 0.0, edit.extra_lift])
    targets = [pin.SE3(b.rotation, b.translation + w_pos[t] * offset + w_lift[t] * up)
               for t, b in enumerate(commanded_bases(ref))]
    if edit.grasp_yaw:
        Y = yaw_about(ref.object_pose[0, :3], np.zeros(2), float(edit.grasp_yaw))
        targets = [Y * b for b in targets]
    hand = _actuated_hand(ref)
    sq = np.zeros(6)
    sq[list(SQUEEZE_JOINTS)] = edit.squeeze
    hand = hand + w_sq[:, None] * sq
    hand[:, 2:] = np.minimum(hand[:, 2:], FINGER_Q1_CAP)
    return targets, hand


def _actuated_hand(ref: RobotReference) -> np.ndarray:
    return ref.qpos[:, 7:][:, [0, 1, 2, 4, 6, 8]].copy()  # HAND_JOINTS -> HAND_ACTUATED


def edit_reference(ref: RobotReference, edit: ReferenceEdit) -> RobotReference:
    """The reference with `edit` applied (see ReferenceEdit); identity edits return `ref` itself."""
    if edit.is_identity:
        return ref
    targets, hand = _edit_targets(ref, edit)
    prov = dict(ref.provenance, edit=edit.as_dict(), edited_from=ref.name)
    return _resolve(ref, targets, hand, ref.object_pose.copy(), ref.name, prov)


def yaw_about(center: np.ndarray, dxy: np.ndarray, yaw: float) -> pin.SE3:
    """World transform: rotate by `yaw` about the vertical axis through `center`, then shift by dxy."""
    c, s = np.cos(yaw), np.sin(yaw)
    R = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    p = np.asarray(center, dtype=np.float64)
    shift = np.array([dxy[0], dxy[1], 0.0])
    return pin.SE3(R, p - R @ p + shift)


def object_shift(reference, obj_init_pose: np.ndarray) -> tuple[np.ndarray, float]:
    """(dxy [2], yaw) of the object's initial pose relative to the reference's first object pose."""
    r0 = quat_to_matrix_np(np.asarray(reference.object_pose[0, 3:], dtype=np.float64))
    r1 = quat_to_matrix_np(np.asarray(obj_init_pose[3:], dtype=np.float64))
    d = r1 @ r0.T
    yaw = float(np.arctan2(d[1, 0], d[0, 0]))
    return np.asarray(obj_init_pose[:2] - reference.object_pose[0, :2], dtype=np.float64), yaw


def _moved_object(ref: RobotReference, D: pin.SE3) -> np.ndarray:
    """[T, 7] the reference's object trajectory moved by the world transform D."""
    return np.stack([se3_to_pose(D * pose_to_se3(p)) for p in ref.object_pose])


def transform_reference(ref: RobotReference, dxy: np.ndarray, yaw: float) -> RobotReference:
    """The object-centric reference for an object placed at the reference's initial pose shifted by
    dxy (m, world) and turned by yaw (rad, about world z through its centre): the hand trajectory and
    the object trajectory move with it; fingertips in the object frame are unchanged up to IK error."""
    D = yaw_about(ref.object_pose[0, :3], np.asarray(dxy, dtype=np.float64), float(yaw))
    targets = [D * b for b in commanded_bases(ref)]
    obj = _moved_object(ref, D)
    prov = dict(ref.provenance, object_shift=[float(dxy[0]), float(dxy[1]), float(yaw)])
    return _resolve(ref, targets, _actuated_hand(ref), obj, ref.name, prov)


def edit_and_move(ref: RobotReference, edit: ReferenceEdit, dxy: np.ndarray, yaw: float) -> RobotReference:
    """`transform_reference(edit_reference(ref, edit), dxy, yaw)` with one arm IK instead of two: the edited
    hand-base targets are moved with the object and solved once (an edit policy's decision, where the IK
    was most of its wall time; docs/edit_policy_plan.md). Equal to the two-step result up to IK tolerance."""
    targets, hand = _edit_targets(ref, edit) if not edit.is_identity else (commanded_bases(ref), _actuated_hand(ref))
    D = yaw_about(ref.object_pose[0, :3], np.asarray(dxy, dtype=np.float64), float(yaw))
    obj = _moved_object(ref, D)
    prov = dict(ref.provenance, edit=edit.as_dict(), edited_from=ref.name,
                object_shift=[float(dxy[0]), float(dxy[1]), float(yaw)])
    return _resolve(ref, [D * t for t in targets], hand, obj, ref.name, prov)



def edit_fields(n: int) -> tuple[str, ...]:
    """The ReferenceEdit fields of an edit policy's n-dim action: EDIT_FIELDS, then grasp_yaw when n = 6."""
    fields = EDIT_FIELDS + (GRASP_YAW,)
    if n not in (len(EDIT_FIELDS), len(fields)):
        raise ValueError(f"an edit policy's action has {len(EDIT_FIELDS)} or {len(fields)} values ({', '.join(fields)}), got {n}")
    return fields[:n]


def edit_from_action(action, init: np.ndarray, half: np.ndarray, ramp: int) -> ReferenceEdit:
    """The ReferenceEdit of an edit policy's action in [-1, 1]^n (clipped): init + action * half, in edit_fields(n)
    order (n = len(half): 5, or 6 with grasp_yaw)."""
    a = np.clip(np.asarray(action, dtype=np.float64).reshape(-1), -1.0, 1.0)
    half = np.asarray(half, dtype=np.float64)
    if a.shape != half.shape:
        raise ValueError(f"edit policy action has {a.size} values, its box {half.size}")
    return ReferenceEdit(**{k: float(v) for k, v in zip(edit_fields(half.size), np.asarray(init) + a * half)},
                         ramp=int(ramp))


EDIT_RULE_NAME = "edit_rule.npz"  # an edit policy's artifact, beside its metrics.json


@dataclass(frozen=True)
class EditRule:
    """A pose-conditioned edit (a trained edit policy, adadex.algos.edit_policy, as plain numpy): features
    (dx / p_max, dy / p_max, yaw / yaw_max) of the object's initial pose relative to the reference's -> a Tanh MLP
    -> tanh -> edit = init + action * half (edit_fields order: EDIT_PARAMS, then grasp_yaw if the box has 6). Keeps the hash of the reference it was trained
    on, so a skill or an env cannot apply it to another one unnoticed."""

    weights: tuple[np.ndarray, ...]  # W0, b0, W1, b1, ... (Linear layers, torch layout [out, in])
    init: np.ndarray
    half: np.ndarray
    p_max: float
    yaw_max: float  # rad
    ramp: int
    reference_hash: str
    train_steps: int = 0  # simulated steps its training took (a run built on it counts them)
    first_success_step: int | None = None  # its training's first successful episode (steps)

    def action(self, dxy: np.ndarray, yaw: float) -> np.ndarray:
        h = np.array([dxy[0] / self.p_max, dxy[1] / self.p_max, yaw / self.yaw_max], dtype=np.float64)
        layers = list(zip(self.weights[0::2], self.weights[1::2]))
        for i, (w, b) in enumerate(layers):
            h = w @ h + b
            if i < len(layers) - 1:
                h = np.tanh(h)
        return np.tanh(h)

    def edit_for(self, dxy: np.ndarray, yaw: float) -> ReferenceEdit:
        return edit_from_action(self.action(dxy, yaw), self.init, self.half, self.ramp)

    def save(self, path) -> None:
        from adadex.io import save_npz_atomic

        arrays = {f"w{i}": np.asarray(w, dtype=np.float64) for i, w in enumerate(self.weights)}
        first = -1 if self.first_success_step is None else int(self.first_success_step)
        arrays.update(init=self.init, half=self.half, scalars=np.array([self.p_max, self.yaw_max, self.ramp], dtype=np.float64),
                      reference_hash=np.array(self.reference_hash), steps=np.array([int(self.train_steps), first], dtype=np.int64))
        save_npz_atomic(path, arrays)

    @classmethod
    def load(cls, path) -> EditRule:
        """The rule saved at `path`; a file that is not a whole, finite rule (missing arrays, layer shapes that do not
        chain from the 3 pose features to the edit box, NaN / inf) -> a ValueError naming the file, in one line."""
        from adadex.io import read_npz

        z = read_npz(path, ValueError, "edit rule")
        missing = [k for k in ("w0", "w1", "init", "half", "scalars", "reference_hash", "steps") if k not in z]
        if missing:
            raise ValueError(f"edit rule {path}: missing {', '.join(missing)}")
        n = sum(1 for k in z if k.startswith("w"))
        shapes = {k: list(np.shape(z[k])) for k in ("scalars", "steps", "reference_hash")}
        if shapes != {"scalars": [3], "steps": [2], "reference_hash": []}:
            raise ValueError(f"edit rule {path}: scalars [3], steps [2] and a reference_hash string expected, got "
                             f"shapes {shapes}")
        try:
            ws = tuple(np.asarray(z[f"w{i}"], dtype=np.float64) for i in range(n))
            init, half = np.asarray(z["init"], dtype=np.float64), np.asarray(z["half"], dtype=np.float64)
            scalars = np.asarray(z["scalars"], dtype=np.float64)
            steps, first = (int(v) for v in z["steps"])
        except KeyError as e:
            raise ValueError(f"edit rule {path}: weights w0..w{n - 1} expected, {e} missing") from None
        except (TypeError, ValueError) as e:
            raise ValueError(f"edit rule {path}: not numbers: {str(e).splitlines()[0]}") from None
        if not np.all(np.isfinite(scalars)):
            raise ValueError(f"edit rule {path}: NaN or inf in scalars (p_max, yaw_max, ramp)")
        p_max, yaw_max, ramp = (float(v) for v in scalars)
        rule = cls(ws, init, half, p_max, yaw_max, int(ramp), str(z["reference_hash"]), steps,
                   None if first < 0 else first)
        bad = rule.problem()
        if bad:
            raise ValueError(f"edit rule {path}: {bad}")
        return rule

    def problem(self) -> str | None:
        """What makes this rule unusable (one phrase), or None: the Linear layers must chain from the 3 pose features
        to the edit box (5 values, or 6 with grasp_yaw), every number must be finite and the ranges positive."""
        ws = self.weights
        if len(ws) < 2 or len(ws) % 2:
            return f"{len(ws)} weight arrays, expected (W, b) pairs"
        fan_in = 3  # dx / p_max, dy / p_max, yaw / yaw_max (EditRule.action)
        for i, (w, b) in enumerate(zip(ws[0::2], ws[1::2])):
            if w.ndim != 2 or b.ndim != 1 or w.shape[1] != fan_in or b.shape[0] != w.shape[0]:
                return (f"layer {i}: W {list(w.shape)}, b {list(b.shape)} do not fit an input of {fan_in} "
                        f"(W [out, {fan_in}], b [out])")
            fan_in = w.shape[0]
        n = (len(EDIT_FIELDS), len(EDIT_FIELDS) + 1)
        if self.init.shape != self.half.shape or self.half.shape not in ((n[0],), (n[1],)) or fan_in != self.half.size:
            return (f"output of {fan_in} values, init {list(self.init.shape)}, half {list(self.half.shape)}: the edit "
                    f"box has {n[0]} ({', '.join(EDIT_FIELDS)}) or {n[1]} (+ {GRASP_YAW}) values")
        arrays = {**{f"w{i}": w for i, w in enumerate(ws)}, "init": self.init, "half": self.half,
                  "scalars": np.array([self.p_max, self.yaw_max, self.ramp], dtype=np.float64)}
        nonfinite = [k for k, a in arrays.items() if not np.all(np.isfinite(a))]
        if nonfinite:
            return f"NaN or inf in {', '.join(nonfinite)}"
        if not (self.p_max > 0 and self.yaw_max > 0 and self.ramp >= 0 and np.all(self.half >= 0)):
            return (f"p_max {self.p_max:g} and yaw_max {self.yaw_max:g} must be > 0, ramp {self.ramp} and half "
                    f"{self.half.tolist()} >= 0")
        return None


def load_edit(spec) -> tuple[ReferenceEdit, dict]:
    """(ReferenceEdit, provenance) from a dict of ReferenceEdit fields or a path to an edit search's
    metrics.json / edit.json (its "edit" entry). provenance: {"steps": the search's total_steps (0 for a
    dict), "first_success_step": the search's first success (None if unknown)}."""
    import json
    from pathlib import Path

    info = {"steps": 0, "first_success_step": None}
    if isinstance(spec, (str, Path)):
        path = Path(spec)
        if not path.exists():
            raise FileNotFoundError(f"reference edit {path} does not exist (run the edit search first: +exp=demo_edit_oc)")
        try:
            data = json.loads(path.read_text())
            fields = data["edit"]
            info = {"steps": int(data.get("total_steps", 0)), "first_success_step": data.get("first_success_step")}
        except (ValueError, KeyError, TypeError) as e:
            raise ValueError(f"reference edit {path}: no readable 'edit' entry ({type(e).__name__})") from None
    else:
        fields = dict(spec)
    try:
        return ReferenceEdit(**fields), info
    except TypeError as e:
        raise ValueError(f"reference edit: {e}") from None


EDITED_REFERENCE_NAME = "edited_reference.npz"  # the edit search's artifact, beside its metrics.json


def edited_reference(ref: RobotReference, edit: ReferenceEdit, search: dict) -> RobotReference:
    """The artifact an edit search leaves: `ref` with `edit` applied, its provenance carrying the search
    (`search`: total_steps, first_success_step, exp / task / seed / commit ...) and the base reference's hash,
    so a run that trains on it counts the search's steps and names what it started from. An env takes it
    as any reference (`env.reference=<path>.npz`)."""
    out = edit_reference(ref, edit)
    prov = dict(out.provenance)
    prov["edit_search"] = {**search, "edit": edit.as_dict(), "base_reference_hash": ref.content_hash()}
    return replace(out, provenance=prov)


def search_provenance(ref: RobotReference) -> dict | None:
    """The `edit_search` provenance of an edited-reference artifact (None for any other reference)."""
    info = ref.provenance.get("edit_search")
    return dict(info) if isinstance(info, dict) else None


def export_edited_reference(metrics_path, out_path=None) -> tuple[RobotReference, str]:
    """Rebuild the artifact of an edit search from its metrics.json (a search run before searches wrote
    one): the base reference is found by the result's `reference_hash` among the shipped kinematic,
    refined and version-1 files of its task. Returns (reference, where it was written)."""
    import json
    from pathlib import Path

    from adadex.retarget.build import REFINED_DIR, load_kinematic_reference

    metrics_path = Path(metrics_path)
    m = json.loads(metrics_path.read_text())
    if "edit" not in m:
        raise ValueError(f"{metrics_path}: no 'edit' entry (not an edit search's result)")
    task, want = str(m["env"]), m.get("reference_hash")
    candidates = []
    try:
        candidates.append(load_kinematic_reference(task))
    except Exception:  # noqa: BLE001 - no kinematic file for this task
        pass
    data = Path(REFINED_DIR).parent
    for path in (Path(REFINED_DIR) / f"{task}.npz", data / "references_v1" / f"{task}.npz"):
        if path.is_file():
            candidates.append(RobotReference.load(path))
    base = next((r for r in candidates if r.content_hash() == want), None)
    if base is None:
        raise ValueError(f"{metrics_path}: its reference {want} is none of {task}'s shipped files "
                         f"({', '.join(r.content_hash() for r in candidates)})")
    info = {k: m.get(k) for k in ("exp", "env", "seed", "sweep", "git_commit", "total_steps", "first_success_step",
                                  "test_success_rate", "test_sigma")}
    info["exported_from"] = metrics_path.as_posix()
    ref = edited_reference(base, ReferenceEdit(**m["edit"]), info)
    out = Path(out_path) if out_path is not None else metrics_path.parent / EDITED_REFERENCE_NAME
    ref.save(out)
    return ref, str(out)

