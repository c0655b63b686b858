"""Per-frame fingertip retargeting of a floating Ability hand (NLopt, analytic gradients).

Decision variables per frame: the 6 actuated hand values (HAND_ACTUATED order; the 4 mimic joints are
derived) and a 6-DoF delta of the floating hand base pose around the warm start (previous frame's
solution; first frame: the human wrist mapped through R_WRIST_TO_BASE):

    R = exp(w) R0,  p = p0 + dp.

Cost (metres^2; weights in HandSettings):

    sum_i ||x_i - (p + R f_i(a))||^2                     fingertips (x_i: human, optionally scaled)
    + beta ||a - a_prev||^2                              the paper's temporal term on the hand joints
    + base_smooth_pos ||dp||^2 + base_smooth_rot ||w||^2  temporal term on the floating base
    + wrist_pos ||p - p_h||^2 + wrist_rot ||w - log(R_h R0^T)||^2   stay near the human wrist

subject to joint limits (finger flexors <= FINGER_Q1_CAP) and a box on the base delta.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from adadex.geometry import rodrigues_np, skew_np
from adadex.optional import optional_import
from adadex.retarget.kinematics import hand_bounds, robot_kinematics

pin = optional_import("pinocchio", "building robot references (retargeting)", "pin")
nlopt = optional_import("nlopt", "building robot references (retargeting)")

# Fixed rotation from the human wrist frame (adadex.demos.human_demo: x toward the middle knuckle,
# y out of the palm, z toward the thumb) to the Ability `base` link frame. Read off the URDF:
# the fingers extend along +z_base (tips at z ~ +0.17 m), flexing moves the tips toward +y_base
# (palm normal), and the thumb sits at -x_base. Columns: base axes expressed in the wrist frame.
R_WRIST_TO_BASE = np.array(
    [
        [0.0, 0.0, 1.0],  # x_base = -z_wrist, y_base = y_wrist, z_base = x_wrist
        [0.0, 1.0, 0.0],
        [-1.0, 0.0, 0.0],
    ]
)


@dataclass(frozen=True)
class HandSettings:
    # Project choice: 1.0 = no scaling. The free base absorbs the human/robot size gap, and the robot
    # fingertips land where the human's touched the object (what the object-relative rewards need).
    tip_scale: float = 1.0
    # paper's beta (m^2 per rad^2; value a project choice): a 0.1 rad step costs like 1 mm on one tip
    beta: float = 1e-4
    base_smooth_pos: float = 1e-3  # project choice (dimensionless: a 1 cm base step costs like 0.3 mm)
    base_smooth_rot: float = 1e-4  # project choice (m^2 per rad^2)
    # Project choice (measured on the synthetic demos): 0.2 keeps the base ~15 mm from the mapped wrist
    # (0.05 let it slide ~30 mm with 2 cm frame-to-frame wander for 2 mm less fingertip error).
    wrist_pos_weight: float = 0.2  # 1 cm from the wrist costs like 2 mm on each of the 5 tips
    wrist_rot_weight: float = 1e-2  # 0.1 rad costs like 1 mm^2 ... i.e. (0.45 mm)^2 per tip
    base_offset: tuple[float, float, float] = (0.0, 0.0, 0.0)  # base origin in the wrist frame (m)
    base_rot_offset: tuple[float, float, float] = (0.0, 0.0, 0.0)  # base rotation offset (rotvec, wrist frame)
    max_base_step_pos: float = 0.05  # box on dp per frame (m)
    max_base_step_rot: float = 0.5  # box on w per frame (rad)
    init_actuated: tuple[float, ...] = (-0.8, 0.4, 0.3, 0.3, 0.3, 0.3)  # first-frame start (thumb_q1 ... pinky_q1)
    first_frame_restarts: int = 4  # extra random starts on frame 0 (deterministic seed)
    algorithm: str = "LD_SLSQP"
    max_eval: int = 200
    ftol_rel: float = 1e-10
    xtol_rel: float = 1e-9


@dataclass
class HandResult:
    actuated: np.ndarray  # [T, 6]
    base_pos: np.ndarray  # [T, 3] world
    base_rot: np.ndarray  # [T, 3, 3] world
    tip_err: np.ndarray  # [T, 5] distance to the (scaled) targets (m)
    evals: int


def wrist_to_base(wrist_pos: np.ndarray, wrist_R: np.ndarray, s: HandSettings) -> tuple[np.ndarray, np.ndarray]:
    """Human wrist pose(s) -> Ability base pose(s) in world: ([..., 3], [..., 3, 3])."""
    R = wrist_R @ _rotvec(np.asarray(s.base_rot_offset, dtype=np.float64)) @ R_WRIST_TO_BASE
    p = wrist_pos + wrist_R @ np.asarray(s.base_offset)
    return p, R


def _rotvec(v: np.ndarray) -> np.ndarray:
    # Not geometry.rotvec_to_matrix_np: that one re-normalises the axis once more, which moves the last
    # bits, and the shipped references must rebuild bit-identical.
    n = float(np.linalg.norm(v))
    return np.eye(3) if n < 1e-15 else rodrigues_np(v / n, n)


class _FrameProblem:
    """Cost and gradient of one frame; x = [a(6), dp(3), w(3)]."""

    def __init__(self, s: HandSettings) -> None:
        self.s = s
        self.k = robot_kinematics()
        self.evals = 0
        self.best_f = np.inf
        self.best_x: np.ndarray | None = None

    def setup(self, targets, p0, R0, a_prev, p_h, R_h, smooth: bool) -> None:
        self.targets, self.p0, self.R0, self.a_prev = targets, p0, R0, a_prev
        self.p_h = p_h
        self.w_h = pin.log3(R_h @ R0.T)
        self.smooth = smooth

    def pose(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return self.p0 + x[6:9], pin.exp3(x[9:12]) @ self.R0

    def __call__(self, x: np.ndarray, grad: np.ndarray) -> float:
        self.evals += 1
        s = self.s
        a, dp, w = x[:6], x[6:9], x[9:12]
        Ew = pin.exp3(w)
        R = Ew @ self.R0
        p = self.p0 + dp
        P, J = self.k.hand_tips_local(a, jacobian=grad.size > 0)
        r = p + P @ R.T - self.targets  # [5, 3]
        da = a - self.a_prev
        dw = w - self.w_h
        dph = p - self.p_h
        beta = s.beta if self.smooth else 0.0  # frame 0 has no previous frame
        f = float(np.sum(r * r)) + beta * float(da @ da)
        f += s.wrist_pos_weight * float(dph @ dph) + s.wrist_rot_weight * float(dw @ dw)
        if self.smooth:
            f += s.base_smooth_pos * float(dp @ dp) + s.base_smooth_rot * float(w @ w)
        if grad.size > 0:
            ga = 2.0 * np.einsum("ik,ikj->j", r @ R, J) + 2.0 * beta * da
            gp = 2.0 * r.sum(axis=0) + 2.0 * s.wrist_pos_weight * dph
            Jr = pin.Jexp3(w)
            V = P @ self.R0.T  # v_i = R0 f_i
            rl = r @ Ew  # Ew^T r_i
            gw = np.zeros(3)
            for i in range(5):
                gw += skew_np(V[i]) @ rl[i]
            gw = 2.0 * Jr.T @ gw + 2.0 * s.wrist_rot_weight * dw
            if self.smooth:
                gp += 2.0 * s.base_smooth_pos * dp
                gw += 2.0 * s.base_smooth_rot * w
            grad[:6] = ga
            grad[6:9] = gp
            grad[9:12] = gw
        if f < self.best_f:
            self.best_f, self.best_x = f, x.copy()
        return f


def _make_opt(s: HandSettings, fun: _FrameProblem) -> nlopt.opt:
    lo_a, hi_a = hand_bounds()
    opt = nlopt.opt(getattr(nlopt, s.algorithm), 12)
    opt.set_lower_bounds(np.concatenate([lo_a, -s.max_base_step_pos * np.ones(3), -s.max_base_step_rot * np.ones(3)]))
    opt.set_upper_bounds(np.concatenate([hi_a, s.max_base_step_pos * np.ones(3), s.max_base_step_rot * np.ones(3)]))
    opt.set_min_objective(fun)
    opt.set_maxeval(s.max_eval)
    opt.set_ftol_rel(s.ftol_rel)
    opt.set_xtol_rel(s.xtol_rel)
    return opt


def _solve(opt: nlopt.opt, fun: _FrameProblem, x0: np.ndarray) -> tuple[np.ndarray, float]:
    lo, hi = opt.get_lower_bounds(), opt.get_upper_bounds()
    x0 = np.clip(x0, lo, hi)
    fun.best_f, fun.best_x = np.inf, None
    try:
        opt.optimize(x0)
    except nlopt.RoundoffLimited:  # SLSQP stalls at machine precision: keep the best point it reached
        pass
    if fun.best_x is None:
        return x0, fun(x0, np.empty(0))
    return fun.best_x, fun.best_f


def retarget_hand(
    tips: np.ndarray, wrist_pos: np.ndarray, wrist_R: np.ndarray, settings: HandSettings | None = None
) -> HandResult:
    """Retarget a fingertip sequence.

    tips [T, 5, 3] human fingertips (world), wrist_pos [T, 3], wrist_R [T, 3, 3] (human wrist frame).
    """
    s = settings or HandSettings()
    T = tips.shape[0]
    targets = wrist_pos[:, None, :] + s.tip_scale * (tips - wrist_pos[:, None, :])
    p_h, R_h = wrist_to_base(wrist_pos, wrist_R, s)
    fun = _FrameProblem(s)
    opt = _make_opt(s, fun)
    lo_a, hi_a = hand_bounds()

    A = np.empty((T, 6))
    P = np.empty((T, 3))
    Rs = np.empty((T, 3, 3))
    a_prev = np.clip(np.asarray(s.init_actuated, dtype=np.float64), lo_a, hi_a)
    p0, R0 = p_h[0].copy(), R_h[0].copy()
    for t in range(T):
        first = t == 0
        fun.setup(targets[t], p0, R0, a_prev, p_h[t], R_h[t], smooth=not first)
        if first:
            # frame 0: no temporal terms; init_actuated plus a few deterministic random starts.
            rng = np.random.default_rng(0)
            starts = [np.concatenate([a_prev, np.zeros(6)])]
            for _ in range(s.first_frame_restarts):
                starts.append(np.concatenate([rng.uniform(lo_a, hi_a), np.zeros(6)]))
            best = None
            for x0 in starts:
                x, fx = _solve(opt, fun, x0)
                if best is None or fx < best[1]:
                    best = (x, fx)
            x = best[0]
        else:
            x, _ = _solve(opt, fun, np.concatenate([a_prev, np.zeros(6)]))
        p, R = fun.pose(x)
        A[t], P[t], Rs[t] = x[:6], p, R
        a_prev, p0, R0 = x[:6].copy(), p, R
    err = tip_errors(A, P, Rs, targets)
    return HandResult(actuated=A, base_pos=P, base_rot=Rs, tip_err=err, evals=fun.evals)


def tip_errors(A: np.ndarray, P: np.ndarray, Rs: np.ndarray, targets: np.ndarray) -> np.ndarray:
    """[T, 5] distances between floating-hand fingertips and targets."""
    k = robot_kinematics()
    out = np.empty(targets.shape[:2])
    for t in range(A.shape[0]):
        loc, _ = k.hand_tips_local(A[t], jacobian=False)
        out[t] = np.linalg.norm(P[t] + loc @ Rs[t].T - targets[t], axis=-1)
    return out


@dataclass(frozen=True)
class WristOffsetSettings:
    """Per-demo offset of the robot hand base from the mapped human wrist (project choice).

    The Ability hand is smaller than a human hand, so with the human wrist its fingertips cannot reach the
    points the human touched. The offset (translation + rotation, in the wrist frame) is found by the
    floating-hand retargeting at the grasp frames with a weak pull toward the wrist (`weight`: 1 cm of
    offset costs like `sqrt(weight)` cm on one fingertip), averaged over those frames, and then applied to
    every frame, so approach, closure and lift all move with the same hand placement.
    """

    enabled: bool = True
    weight: float = 0.02
    rot_weight: float = 1e-3
    frames_before_grasp: int = 6  # grasp frames = the closure's last frames (demo frames)
    max_offset: float = 0.08  # m; a larger one means the demo and the robot disagree (error)
    # the palm (thicker than a human's, thumb base protruding) must clear the object by this much from the
    # pre-grasp to the grasp frame: the offset is pushed back along the surface normal until it does
    palm_margin: float = 0.004  # m
    # per-frame pull toward the offset wrist once the offset is found (HandSettings.wrist_pos_weight):
    # strong, so the per-frame fingertip pull does not drag the palm back into the object
    wrist_pos_weight: float = 20.0
    wrist_rot_weight: float = 1.0


def solve_wrist_offset(tips: np.ndarray, wrist_pos: np.ndarray, wrist_R: np.ndarray, frames: np.ndarray,
                       s: HandSettings, o: WristOffsetSettings) -> tuple[np.ndarray, np.ndarray]:
    """(translation [3], rotvec [3]) of the hand base in the wrist frame that lets the robot fingertips
    reach the human ones at `frames`; zero when disabled."""
    if not o.enabled or len(frames) == 0:
        return np.zeros(3), np.zeros(3)
    from dataclasses import replace

    loose = replace(s, wrist_pos_weight=o.weight, wrist_rot_weight=o.rot_weight, max_base_step_pos=0.1,
                    max_base_step_rot=0.8, first_frame_restarts=max(s.first_frame_restarts, 4))
    res = retarget_hand(tips[frames], wrist_pos[frames], wrist_R[frames], loose)
    p_h, R_h = wrist_to_base(wrist_pos[frames], wrist_R[frames], s)
    dp = np.einsum("tji,tj->ti", wrist_R[frames], res.base_pos - p_h)  # in the wrist frame
    dr = np.stack([pin.log3(wrist_R[f].T @ res.base_rot[i] @ R_h[i].T @ wrist_R[f])
                   for i, f in enumerate(frames)])
    return dp.mean(axis=0), dr.mean(axis=0)
