"""References refined in simulation ("version 3"): the kinematic reference, made a grasp the simulator holds.

Kinematic retargeting (adadex.retarget.build, "version 2") matches the human fingertips, but a rigid robot
hand tracked by PD drives does not end where its kinematics say: the fingers stop at the surface, the object
shifts as they close, the arm lags. Two steps turn it into a reference the robot can follow and grasp with:

1. **A grasp edit found in simulation.** CEM over `ReferenceEdit` (hand base toward / beside / above the
   object, a flexor squeeze, extra lift; with a 6-value box also grasp_yaw, the hand turned about the object's
   vertical axis), each candidate replayed open loop at the fixed initial pose
   (sigma = 0). Score: success, else a share for lift, plus a share for steps with the contact gate on.
   The edited joints are rate limited to the retargeting's joint speed limits, so the timing contract holds.
2. **Targets the robot reaches.** The best candidate is replayed once more and recorded. The refined
   reference keeps the edited joint *commands* (`qpos`, what a replay sends), but its fingertips, hand base
   and object poses are the *recorded* ones, resampled onto the reference's frame times. The reward's
   targets are then states the simulated robot has actually been in while the object moved in its hand.

The refined file records the hash of the kinematic reference it came from; `load_reference` refuses a stale
one. Every simulated step of the search is counted in the provenance.

    python -m adadex.algos.refine [task ...] [--generations 12] [--seed 0]
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from dataclasses import asdict, dataclass, replace
from pathlib import Path

import numpy as np

from adadex.algos import cem
from adadex.algos.episode_score import lift_score
from adadex.algos.refine_report import report_table, reports_a_shipped_grasp
from adadex.config import EDIT_PARAMS
from adadex.envs.spec import CONTROL_FREQ, HORIZON
from adadex.geometry import pose_estimate_error
from adadex.retarget.build import REFINED_DIR, RetargetSettings, frame_gap, rate_limit
from adadex.retarget.edit import GRASP_YAW, ReferenceEdit, edit_fields, edit_reference
from adadex.retarget.reference import RobotReference
from adadex.robot import expand_hand

REFINE_VERSION = 1
PARAMS = EDIT_PARAMS


@dataclass(frozen=True)
class RefineSettings:
    """CEM over one grasp edit at the fixed pose (project choices; docs/retargeting.md, version 3)."""

    generations: int = 12
    population: int = 24
    elites: int = 6
    smoothing: float = 0.6  # new mean / std = smoothing * elite statistic + (1 - smoothing) * old
    uniform_generations: int = 1  # the first generation samples the whole box
    restart_after: int = 6  # generations without a success after which the search starts over (uniform again)
    min_std_fraction: float = 0.08
    # m, m, m, rad, m (PARAMS order); a sixth value bounds grasp_yaw (rad), which the default box leaves out
    lower: tuple[float, ...] = (-0.02, -0.04, -0.06, 0.0, 0.0)
    upper: tuple[float, ...] = (0.06, 0.04, 0.04, 1.0, 0.08)
    init_mean: tuple[float, ...] = (0.0, 0.0, 0.0, 0.4, 0.02)  # grasp_yaw, when searched, starts at 0
    ramp_s: float = 0.5  # the edit fades in over this long before the pre-grasp (and the squeeze after it)
    gate_credit: float = 0.25  # score share for the contact gate: gate_credit * min(gate steps, gate_steps_full) / gate_steps_full
    gate_steps_full: int = 10
    lift_credit: float = 0.5  # a failed candidate scores lift_credit * lift / success height
    # a successful candidate is replayed robust_episodes more times with the object's initial pose perturbed
    # (pose noise robust_sigma: 1 cm, 6 deg at 0.2) and scores robust_credit * its success rate there, so the
    # search prefers a grasp with a margin over a knife-edge one
    robust_episodes: int = 2
    robust_sigma: float = 0.2
    robust_credit: float = 0.5
    # robust_move: the perturbed replays move the candidate with the object (the object-centric move every edit
    # policy makes: transform_reference, the arm re-solved) and start the robot at the moved first frame, no pose
    # drawn again; a grasp is then scored as the edit policy will use it over the range, reach included
    robust_move: bool = False
    # with robust_move: the reference is moved to a pose estimate, the true pose plus Gaussian error of this std
    # (mm on each horizontal axis, deg of yaw), drawn from the replay's seed, as an edit policy under
    # edit_policy.pose_estimate_noise reads it
    robust_estimate_noise: tuple[float, float] = (0.0, 0.0)
    # None: a perturbed replay wins when it lifts at some step; a number: when the object is still up after the full
    # horizon and this many seconds more of the last command (the test protocol's held rate, eval.hold_s)
    robust_hold_s: float | None = None
    # robust_fresh: each generation replays its candidates on poses of its own (the same poses for every candidate
    # of that generation), so the search cannot fit a grasp to one fixed handful of poses
    robust_fresh: bool = False
    # validate_top > 0: after the search, the validate_top best lifting candidates are replayed (as the robust
    # replays) on validate_episodes poses no search replay used, and the one that wins most of them is chosen
    # (ties: the search score); the selection the fresh poses' noise would otherwise make by luck
    validate_top: int = 0
    validate_episodes: int = 0
    horizon: int = HORIZON
    control_freq: int = CONTROL_FREQ
    lead: int | None = None  # replay lead (None: pd_lead_steps)
    seed: int = 0

    def to_dict(self) -> dict:
        return asdict(self)

    @property
    def params(self) -> tuple[str, ...]:
        """The edit fields searched: PARAMS, then grasp_yaw when the box has six values."""
        return edit_fields(len(self.lower))

    def start_mean(self) -> np.ndarray:
        """init_mean in `params` order (a field it does not name starts at 0)."""
        m = np.zeros(len(self.params))
        m[: len(self.init_mean)] = self.init_mean
        return m


@dataclass
class Candidate:
    x: np.ndarray
    score: float
    success: bool
    max_lift: float
    gate_steps: int
    steps: int
    robust_wins: int = 0
    validation_wins: int | None = None


VALIDATION_SEED_OFFSET = 5_000  # validation replays' seeds: search seed base + this + episode (search replays stay below)


def replay_seed(s: RefineSettings, generation: int, episode: int) -> int:
    """Reset seed of robust replay `episode` of a candidate in `generation` (0-based): the same poses every
    generation, or with robust_fresh a generation's own; all below the validation replays' seeds."""
    k = generation * s.robust_episodes + episode if s.robust_fresh else episode
    if k >= VALIDATION_SEED_OFFSET:
        raise ValueError(f"refine: {generation + 1} generations x {s.robust_episodes} fresh replays run into the "
                         f"validation replays' seeds (at most {VALIDATION_SEED_OFFSET} search replays)")
    return _seed_base(s) + k


def validation_seed(s: RefineSettings, episode: int) -> int:
    """Reset seed of validation replay `episode` (the same poses for every validated candidate)."""
    return _seed_base(s) + VALIDATION_SEED_OFFSET + episode


def _seed_base(s: RefineSettings) -> int:
    return 10_000 * (s.seed + 1)


@dataclass
class Recording:
    """States of one replay: index 0 = after reset, i = after control step i (qpos in REFERENCE order)."""

    qpos: np.ndarray  # [S+1, 17]
    tips: np.ndarray  # [S+1, 5, 7] object frame
    hand: np.ndarray  # [S+1, 7] world
    obj: np.ndarray  # [S+1, 7] world
    success: bool
    max_lift: float
    gate_steps: int
    steps: int = 0


def edited(ref: RobotReference, x: np.ndarray, s: RefineSettings, limits: RetargetSettings | None = None) -> RobotReference:
    """`ref` with the edit x (edit_fields order: PARAMS, then grasp_yaw if x has 6 values) applied, ramped over
    ramp_s, the joints rate limited."""
    edit = ReferenceEdit(**{k: float(v) for k, v in zip(edit_fields(len(x)), x)}, ramp=max(int(round(s.ramp_s * ref.fps)), 1))
    out = edit_reference(ref, edit)
    if out is ref:
        return ref
    lim = limits or RetargetSettings()
    q13 = np.concatenate([out.qpos[:, :7], out.qpos[:, 7:][:, [0, 1, 2, 4, 6, 8]]], axis=1)
    q13 = rate_limit(q13, ref.fps, lim)
    qpos = np.concatenate([q13[:, :7], expand_hand(q13[:, 7:])], axis=1)
    return replace(out, qpos=qpos, provenance=dict(out.provenance))


def record(env, ref: RobotReference, s: RefineSettings, sigma: float = 0.0, seed: int | None = None,
           move: bool = False) -> Recording:
    """Reset `env` (pose noise sigma) and replay `ref` open loop, recording the state after reset and every step.
    With a searched grasp_yaw the robot starts at `ref`'s own first frame (the turn moves it too), as it will in
    every env built on the refined reference; otherwise at the env's (the kinematic reference's, which a ramped
    edit leaves unchanged). With `move`, `ref` is first moved with the drawn object pose (object-centric) and the
    robot placed at the moved first frame."""
    from adadex.envs.replay import replay_trace

    u = env.unwrapped
    ref = reset_for(env, ref, s, sigma, s.seed if seed is None else seed, move)
    rows: dict[str, list] = {"qpos": [], "tips": [], "hand": [], "obj": []}

    def grab(*_):
        tips_w, hand, obj = u._world_poses()
        rows["qpos"].append(u._fetch_state()["qpos"][0].cpu().numpy().astype(np.float64))
        rows["hand"].append(hand[0].cpu().numpy().astype(np.float64))
        rows["obj"].append(obj[0].cpu().numpy().astype(np.float64))
        rows["tips"].append(u._relative()["rel_obj"][0, :5].cpu().numpy().astype(np.float64))

    grab()
    tr = replay_trace(env, ref, s.horizon, lead=s.lead, on_step=grab)
    arr = {k: np.asarray(v) for k, v in rows.items()}
    return Recording(qpos=arr["qpos"], tips=arr["tips"], hand=arr["hand"], obj=arr["obj"],
                     success=bool(tr.success.any()), max_lift=tr.max_lift, gate_steps=int(tr.contact_gate().sum()),
                     steps=len(tr.frames))


ESTIMATE_STREAM = 7  # the pose estimate's error stream, beside the replay's reset seed


def reset_for(env, ref: RobotReference, s: RefineSettings, sigma: float, seed: int, move: bool) -> RobotReference:
    """Reset `env` at pose noise `sigma` for a replay of `ref`; returns the reference to replay (`ref`, or with
    `move` `ref` moved with the drawn pose, the robot at its first frame)."""
    u = env.unwrapped
    u.set_pose_noise(float(sigma))
    if GRASP_YAW in s.params:
        u.set_start_qpos(ref.qpos[0])
    env.reset(seed=seed)
    return moved_to_object(u, ref, s.robust_estimate_noise, seed) if move else ref


def moved_to_object(u, ref: RobotReference, estimate_noise=(0.0, 0.0), seed: int = 0) -> RobotReference:
    """`ref` moved with the object's initial pose in the (just reset) env `u` (or with a pose estimate of it:
    `estimate_noise` = std mm, deg, drawn from `seed`), the robot placed at its first frame and holding it (as
    adadex.algos.edit_diagnosis's moved start)."""
    from adadex.retarget.edit import object_shift, transform_reference

    dxy, yaw = object_shift(ref, u.obj_init_pose[0].cpu().numpy().astype(np.float64))
    mm, deg = (float(v) for v in estimate_noise)
    if mm > 0 or deg > 0:
        e_xy, e_yaw = pose_estimate_error([seed, ESTIMATE_STREAM], mm / 1000.0, float(np.radians(deg)))
        dxy, yaw = dxy + e_xy, float(yaw + e_yaw)
    if np.abs(dxy).max() <= 1e-6 and abs(yaw) <= 1e-6:
        return ref
    moved = transform_reference(ref, dxy, yaw)
    u.place_robot(moved.qpos[0])
    return moved


def robust_replay(env, ref: RobotReference, s: RefineSettings, seed: int) -> tuple[bool, int]:
    """One perturbed replay of a candidate (pose noise robust_sigma; moved with the object with robust_move): (won,
    simulated steps). Won = lifted at some step, or with robust_hold_s still up after the horizon and the hold."""
    if s.robust_hold_s is None:
        r = record(env, ref, s, sigma=s.robust_sigma, seed=seed, move=s.robust_move)
        return bool(r.success), r.steps
    from adadex.envs.replay import replay_reference

    u = env.unwrapped
    ref = reset_for(env, ref, s, s.robust_sigma, seed, s.robust_move)
    hold = int(round(float(s.robust_hold_s) * s.control_freq))
    res = replay_reference(env, ref, s.horizon, lead=s.lead, full_horizon=True, hold_steps=hold)
    steps = int(u.elapsed_steps.reshape(-1)[0])
    steps += hold if steps == s.horizon else 0  # the hold runs after a replay that lasted the whole horizon
    return bool(res.held), steps


def score_of(rec: Recording, s: RefineSettings, success_lift: float) -> float:
    gate = s.gate_credit * min(rec.gate_steps, s.gate_steps_full) / s.gate_steps_full
    lift = lift_score(rec.success, rec.max_lift, success_lift, s.lift_credit)
    return float(lift + gate)


def search(env, ref: RobotReference, s: RefineSettings, progress=None) -> tuple[Candidate, list[dict], int, list[dict]]:
    """CEM over the edit box; returns (best candidate seen, per-generation rows, simulated steps, the validated
    candidates: edit, search score, validation wins; empty without validate_top)."""
    rng = np.random.default_rng(s.seed)
    lo, hi = np.asarray(s.lower, dtype=float), np.asarray(s.upper, dtype=float)
    width = hi - lo
    mean = np.clip(s.start_mean(), lo, hi)
    std = 0.35 * width
    success_lift = float(env.unwrapped.success_lift)
    best: Candidate | None = None
    rows, steps, lifters = [], 0, []
    top = 1.0 + s.gate_credit + (s.robust_credit if s.robust_episodes > 0 else 0.0)  # the best score there is
    start = 0  # generation the current (re)start began at
    for g in range(s.generations):
        if best is not None and best.score >= top - 1e-9:
            break  # a grasp with the full contact and robustness credit: nothing left to find
        if not (best and best.success) and g - start >= s.restart_after:
            start, mean, std = g, np.clip(s.start_mean(), lo, hi), 0.35 * width
        xs = cem.sample(rng, mean, std, lo, hi, s.population, uniform=g - start < s.uniform_generations)
        cands = []
        for x in xs:
            cand = edited(ref, x, s)
            rec = record(env, cand, s)
            steps += rec.steps
            score, wins = score_of(rec, s, success_lift), 0
            if rec.success and s.robust_episodes > 0:
                for e in range(s.robust_episodes):
                    win, n = robust_replay(env, cand, s, seed=replay_seed(s, g, e))
                    steps += n
                    wins += win
                score += s.robust_credit * wins / s.robust_episodes
            c = Candidate(x.copy(), score, rec.success, rec.max_lift, rec.gate_steps, rec.steps, int(wins))
            cands.append(c)
            if c.success:
                lifters.append(c)
            if best is None or c.score > best.score:
                best = c
        a = s.smoothing if g - start >= s.uniform_generations else 1.0
        mean, std = cem.update(xs, [c.score for c in cands], mean, std, lo, hi, s.elites, a, s.min_std_fraction)
        row = {"generation": g + 1, "steps": steps, "best_score": best.score, "best_success": best.success,
               "best_lift": round(best.max_lift, 4), "gen_success": float(np.mean([c.success for c in cands])),
               "mean": [round(float(v), 4) for v in mean], "restart_at": start + 1}
        rows.append(row)
        if progress is not None:
            progress(row)
    assert best is not None
    if s.validate_top > 0 and lifters:
        best, n = validated(env, ref, lifters, s, progress)
        steps += n
    return best, rows, steps, [{"edit": {k: float(v) for k, v in zip(s.params, c.x)}, "score": c.score,
                                "validation_wins": c.validation_wins}
                               for c in lifters if c.validation_wins is not None]


def validated(env, ref: RobotReference, lifters: list[Candidate], s: RefineSettings, progress=None) -> tuple[Candidate, int]:
    """The validate_top best lifting candidates (by search score) replayed on validate_episodes poses no search
    replay used; returns (the one with the most wins, ties to the search score; simulated steps). Each keeps its
    validation_wins."""
    top = sorted(lifters, key=lambda c: -c.score)[: s.validate_top]
    steps = 0
    for i, c in enumerate(top):
        cand, wins = edited(ref, c.x, s), 0
        for e in range(s.validate_episodes):
            win, n = robust_replay(env, cand, s, seed=validation_seed(s, e))
            steps += n
            wins += win
        c.validation_wins = int(wins)
        if progress is not None:
            progress({"validation": i + 1, "of": len(top), "score": c.score, "validation_wins": c.validation_wins,
                      "validation_episodes": s.validate_episodes})
    return max(top, key=lambda c: (c.validation_wins, c.score)), steps


def _interp_rows(t_out: np.ndarray, t_in: np.ndarray, x: np.ndarray) -> np.ndarray:
    flat = x.reshape(len(t_in), -1)
    return np.stack([np.interp(t_out, t_in, flat[:, i]) for i in range(flat.shape[1])], axis=1).reshape((len(t_out),) + x.shape[1:])


def _interp_poses(t_out: np.ndarray, t_in: np.ndarray, poses: np.ndarray) -> np.ndarray:
    """[N, K, 7] or [N, 7] poses at times t_in -> at t_out (linear positions, slerped rotations)."""
    from scipy.spatial.transform import Rotation, Slerp

    single = poses.ndim == 2
    p = poses[:, None] if single else poses
    out = np.empty((len(t_out), p.shape[1], 7))
    for k in range(p.shape[1]):
        out[:, k, :3] = _interp_rows(t_out, t_in, p[:, k, :3])
        rot = Slerp(t_in, Rotation.from_quat(p[:, k][:, [4, 5, 6, 3]]))(t_out).as_quat()
        q = rot[:, [3, 0, 1, 2]]
        out[:, k, 3:] = np.where(q[:, :1] < 0, -q, q)
    return out[:, 0] if single else out


def _gap_fps(rec: Recording, ref: RobotReference, control_freq: int, max_gap: float, max_fps: float) -> float:
    """Smallest frame rate (the reference's, or a multiple of control_freq above it) at which the recorded
    fingertips, interpolated, lie <= max_gap apart frame to frame (capped at max_fps)."""
    fps = float(ref.fps)
    while fps < max_fps:
        t = np.arange(int(np.floor((len(rec.tips) - 1) * fps / control_freq)) + 1) / fps
        if frame_gap(_interp_poses(np.minimum(t, (len(rec.tips) - 1) / control_freq),
                                   np.arange(len(rec.tips)) / control_freq, rec.tips)) <= max_gap:
            break
        fps = (np.floor(fps / control_freq) + 1) * control_freq
    return min(fps, max_fps)


def refined_reference(ref: RobotReference, rec: Recording, control_freq: int, lead: int, provenance: dict,
                      max_gap: float | None = None, max_fps: float = 400.0) -> RobotReference:
    """The refined reference: `ref`'s joint commands, the recorded states as targets (see module doc).

    Recorded state i is the state at time i / control_freq. A replay commands the frame `lead` steps
    ahead, so the commands run `lead` steps past the last recorded state; there the state is held.
    With `max_gap`, the frames are made denser (commands interpolated linearly) until consecutive
    recorded fingertip poses lie <= max_gap apart in the trajectory-following distance."""
    fps = _gap_fps(rec, ref, control_freq, max_gap, max_fps) if max_gap is not None else float(ref.fps)
    t_rec = np.arange(len(rec.qpos)) / control_freq
    t_end = min(t_rec[-1] + lead / control_freq, (ref.num_frames - 1) / ref.fps)
    n = int(np.floor(t_end * fps + 1e-9)) + 1
    t_out = np.arange(n) / fps
    t_state = np.minimum(t_out, t_rec[-1])
    t_ref = np.arange(ref.num_frames) / ref.fps
    same = fps == float(ref.fps)

    def per_frame(x):
        return x[:n] if same else _interp_rows(t_out, t_ref, x)

    pre = int(np.argmin(np.abs(t_out - ref.pregrasp_index / ref.fps)))
    prov = dict(provenance)
    for key in ("closure_index",):  # frame indices in the provenance
        if key in prov and not same:
            prov[key] = int(np.argmin(np.abs(t_out - int(prov[key]) / ref.fps)))
    return RobotReference(
        name=ref.name, object_id=ref.object_id, qpos=per_frame(ref.qpos),
        fingertip_rel_obj=_interp_poses(t_state, t_rec, rec.tips), hand_base_pose=_interp_poses(t_state, t_rec, rec.hand),
        object_pose=_interp_poses(t_state, t_rec, rec.obj), pregrasp_index=min(pre, n - 1),
        fingertip_err=per_frame(ref.fingertip_err), ik_err_pos=per_frame(ref.ik_err_pos),
        ik_err_rot=per_frame(ref.ik_err_rot), fps=fps, provenance=prov,
    )


def refine(task: str, s: RefineSettings | None = None, base: RobotReference | None = None, progress=None,
           edit: dict | None = None, search_record: dict | None = None) -> RobotReference:
    """Search, record and build the refined reference of `task` from its kinematic reference.
    With `edit` (PARAMS -> value) the search is skipped and `search_record` (the "refined" provenance of
    the search that found the edit: its curve, steps and commit) is carried over; the steps still count."""
    from adadex.envs.agent import pd_lead_steps
    from adadex.envs.tasks import make_env
    from adadex.provenance import git_commit
    from adadex.retarget.build import load_kinematic_reference
    from adadex.rewards import RewardConfig

    s = s or RefineSettings()
    base = base if base is not None else load_kinematic_reference(task)
    # moved replays cover the whole range: a pose inside the robot's unmoved start is counted, not drawn again
    env = make_env(task, reference=base, horizon=s.horizon, control_freq=s.control_freq,
                   start_check="count" if s.robust_move else "redraw")
    try:
        t0 = time.time()
        if edit is None:
            best, rows, steps, validated_cands = search(env, base, s, progress)
            x, score, wins, search_commit = best.x, best.score, best.robust_wins, git_commit()
            validation = best.validation_wins
        else:
            x = np.array([float(edit[k]) for k in s.params])
            rec0 = search_record or {}
            rows, steps = rec0.get("curve", []), int(rec0.get("search_steps", rec0.get("simulated_steps", 0)))
            score, wins, validation = rec0.get("score"), rec0.get("robust_wins"), rec0.get("validation_wins")
            validated_cands = rec0.get("validated")
            search_commit = rec0.get("search_git_commit", rec0.get("git_commit"))
        ref_edit = edited(base, x, s)
        rec = record(env, ref_edit, s)
        # The env places the object at reference.object_pose[0]; the recorded pose after reset has settled
        # ~0.3 mm from it. Keep the placement the search replayed, so a replay of the refined file is that one.
        rec.obj[0] = base.object_pose[0]
        lead = s.lead if s.lead is not None else pd_lead_steps(s.control_freq)
        prov = dict(ref_edit.provenance)
        prov["refined"] = {
            "version": REFINE_VERSION, "base_reference_hash": base.content_hash(), "task": task,
            "edit": {k: float(v) for k, v in zip(s.params, x)}, "score": score, "robust_wins": wins,
            **({"validation_wins": validation, "validated": validated_cands} if validation is not None else {}),
            "success": rec.success, "max_lift_m": round(rec.max_lift, 4), "contact_gate_steps": rec.gate_steps,
            "recorded_steps": rec.steps, "lead_steps": lead, "search_steps": steps,
            "simulated_steps": steps + rec.steps, "settings": s.to_dict(), "curve": rows,
            "search_git_commit": search_commit, "git_commit": git_commit(), "wall_s": round(time.time() - t0, 1),
        }
        eps = RewardConfig().eps
        out = refined_reference(ref_edit, rec, s.control_freq, lead, prov, max_gap=eps / 2)
        out.provenance["refined"]["max_consecutive_dist"] = round(frame_gap(out.fingertip_rel_obj), 4)
        return out
    finally:
        env.close()


def is_grasp(ref: RobotReference, eps: float) -> tuple[bool, str]:
    """Ship a refined reference only when its recorded replay is a grasp that also lifts from at least one
    perturbed initial pose (not a knife edge) and fits the timing contract."""
    r = ref.provenance["refined"]
    if not r["success"]:
        return False, f"no lifting grasp found (best lift {r['max_lift_m']:.3f} m, contact gate {r['contact_gate_steps']} steps)"
    need = 1 if r["settings"].get("robust_episodes", 0) > 0 else 0
    if (r.get("robust_wins") or 0) < need:
        return False, f"a knife-edge grasp: it lifts at the fixed pose only (0 of {r['settings']['robust_episodes']} perturbed poses)"
    if r.get("validation_wins") is not None and r["validation_wins"] < 1:
        return False, f"a knife-edge grasp: 0 of {r['settings']['validate_episodes']} validation poses"
    if r["max_consecutive_dist"] > eps / 2 + 1e-4:
        return False, f"recorded frames {r['max_consecutive_dist']} apart (> eps / 2)"
    return True, "grasp"


def main(argv: list[str] | None = None) -> int:
    from adadex.envs.registry import TASKS
    from adadex.io import write_text_atomic
    from adadex.rewards import RewardConfig

    ap = argparse.ArgumentParser(prog="python -m adadex.algos.refine", description=__doc__.splitlines()[0])
    ap.add_argument("tasks", nargs="*", help=f"tasks (default: all {len(TASKS)})")
    ap.add_argument("--generations", type=int, default=RefineSettings.generations)
    ap.add_argument("--population", type=int, default=RefineSettings.population)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--lower", type=float, nargs="+", default=None, metavar="X",
                    help=f"the search box's lower corner, {', '.join(PARAMS)} [, grasp_yaw rad] "
                         f"(default: {RefineSettings.lower})")
    ap.add_argument("--upper", type=float, nargs="+", default=None, metavar="X",
                    help=f"the search box's upper corner (default: {RefineSettings.upper})")
    ap.add_argument("--robust-episodes", type=int, default=RefineSettings.robust_episodes,
                    help="perturbed-pose replays of each candidate that lifts at the fixed pose")
    ap.add_argument("--robust-sigma", type=float, default=RefineSettings.robust_sigma,
                    help="their pose noise factor (1 = the paper's whole range)")
    ap.add_argument("--robust-credit", type=float, default=RefineSettings.robust_credit,
                    help="score share for their success rate")
    ap.add_argument("--robust-move", action="store_true",
                    help="move each perturbed replay's reference with the object (object-centric, as an edit policy does)")
    ap.add_argument("--robust-estimate-noise", type=float, nargs=2, default=RefineSettings.robust_estimate_noise,
                    metavar=("MM", "DEG"), help="with --robust-move: move to a pose estimate with this Gaussian error")
    ap.add_argument("--robust-hold-s", type=float, default=None,
                    help="a perturbed replay wins only when the object is still up after the horizon and this hold (s)")
    ap.add_argument("--robust-fresh", action="store_true",
                    help="each generation replays its candidates on poses of its own (not one fixed set for the search)")
    ap.add_argument("--validate-top", type=int, default=0, metavar="K",
                    help="after the search, replay the K best lifting candidates on --validate-episodes new poses and "
                         "choose the one that wins most")
    ap.add_argument("--validate-episodes", type=int, default=0, metavar="N")
    ap.add_argument("--out", type=Path, default=REFINED_DIR, help="where grasps are written (default: the shipped folder)")
    ap.add_argument("--report", type=Path, default=Path("results/refine"),
                    help="one JSON per task (grasp or not: the search's result) goes here; a search that ships nothing "
                         "writes to not_shipped/ in it where a shipped grasp's report is")
    ap.add_argument("--from-dir", type=Path, default=None,
                    help="rebuild from the edits in this folder's <task>.json reports (no search)")
    ap.add_argument("--table", type=Path, default=None, help="print the markdown table of this report folder and exit")
    a = ap.parse_args(argv)
    if a.table is not None:
        print(report_table(a.table))
        return 0
    tasks = a.tasks or list(TASKS)
    unknown = [t for t in tasks if t not in TASKS]
    if unknown:
        print(f"refine: unknown task(s) {unknown}; known: {sorted(TASKS)}", file=sys.stderr)
        return 2
    box = {k: tuple(v) for k, v in (("lower", a.lower), ("upper", a.upper)) if v is not None}
    s = RefineSettings(generations=a.generations, population=a.population, seed=a.seed, robust_episodes=a.robust_episodes,
                       robust_sigma=a.robust_sigma, robust_credit=a.robust_credit, robust_move=a.robust_move,
                       robust_estimate_noise=tuple(a.robust_estimate_noise), robust_hold_s=a.robust_hold_s,
                       robust_fresh=a.robust_fresh, validate_top=a.validate_top, validate_episodes=a.validate_episodes, **box)
    if (s.robust_episodes < 0 or not 0.0 <= s.robust_sigma <= 1.0 or s.robust_credit < 0
            or min(s.robust_estimate_noise) < 0 or (s.robust_hold_s is not None and s.robust_hold_s < 0)):
        print(f"refine: --robust-episodes, --robust-credit, --robust-estimate-noise and --robust-hold-s must be >= 0, "
              f"--robust-sigma in [0, 1]; got {s.robust_episodes}, {s.robust_credit}, {list(s.robust_estimate_noise)}, "
              f"{s.robust_hold_s}, {s.robust_sigma}", file=sys.stderr)
        return 2
    if s.validate_top < 0 or (s.validate_top > 0) != (s.validate_episodes > 0) or s.validate_episodes < 0:
        print(f"refine: --validate-top and --validate-episodes go together, both > 0 (got {s.validate_top}, "
              f"{s.validate_episodes})", file=sys.stderr)
        return 2
    if (s.robust_fresh or s.validate_top) and s.robust_episodes == 0:
        print("refine: --robust-fresh and --validate-top replay like the robust replays: they need --robust-episodes > 0",
              file=sys.stderr)
        return 2
    if any(s.robust_estimate_noise) and not s.robust_move:
        print("refine: --robust-estimate-noise moves the reference to a pose estimate: it needs --robust-move", file=sys.stderr)
        return 2
    if len(s.lower) != len(s.upper) or len(s.lower) not in (len(PARAMS), len(PARAMS) + 1):
        print(f"refine: --lower and --upper need {len(PARAMS)} values ({', '.join(PARAMS)}) or {len(PARAMS) + 1} "
              f"(and grasp_yaw), got {len(s.lower)} and {len(s.upper)}", file=sys.stderr)
        return 2
    if any(lo >= hi for lo, hi in zip(s.lower, s.upper)):
        print(f"refine: the search box is empty: lower {s.lower} must be below upper {s.upper} ({', '.join(s.params)})",
              file=sys.stderr)
        return 2
    eps = RewardConfig().eps
    for task in tasks:
        def show(row, task=task, gens=s.generations):
            if "validation" in row:
                print(f"[{task}] validation {row['validation']}/{row['of']}: search score {row['score']:.3f}, "
                      f"{row['validation_wins']} of {row['validation_episodes']} new poses", flush=True)
                return
            print(f"[{task}] gen {row['generation']:2d}/{gens} steps {row['steps']:6d} best {row['best_score']:.3f} "
                  f"success {row['best_success']} lift {row['best_lift']:.3f} gen-success {row['gen_success']:.2f}", flush=True)

        edit = record0 = None
        if a.from_dir is not None:
            src = a.from_dir / f"{task}.json"
            if src.is_file():
                record0 = json.loads(src.read_text())["refined"]
            elif (a.from_dir / f"{task}.npz").is_file():  # a refined reference file: its provenance
                record0 = RobotReference.load(a.from_dir / f"{task}.npz").provenance["refined"]
            else:
                print(f"refine: no report {src} (or .npz) to rebuild {task} from", file=sys.stderr)
                return 2
            edit, s = record0["edit"], RefineSettings(**{k: tuple(v) if isinstance(v, list) else v
                                                          for k, v in record0["settings"].items()})
        ref = refine(task, s, progress=show, edit=edit, search_record=record0)
        r = ref.provenance["refined"]
        ok, why = is_grasp(ref, eps)
        r["shipped"] = ok
        report = a.report / f"{task}.json"
        if not ok and reports_a_shipped_grasp(report):  # keep the report of the grasp that ships beside it
            report = a.report / "not_shipped" / f"{task}.json"
        report.parent.mkdir(parents=True, exist_ok=True)
        write_text_atomic(report, json.dumps({"task": task, "reason": why, "refined": r}, indent=1) + "\n")
        if ok:
            ref.save(a.out / f"{task}.npz")
        print(f"[{task}] {'wrote ' + str(a.out / (task + '.npz')) if ok else 'not shipped: ' + why}; report {report}: success {r['success']} "
              f"lift {r['max_lift_m']} gate {r['contact_gate_steps']} gap {r['max_consecutive_dist']} fps {ref.fps:g} "
              f"edit {r['edit']} ({r['simulated_steps']} steps)", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
