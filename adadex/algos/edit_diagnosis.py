"""Diagnoses of references and their edits (beyond the paper): open-loop replays, one JSON line per row.

- `squeeze_only(task, squeezes, episodes)`: does a finger squeeze alone (no hand offset) make the open-loop
  replay of the task's shipped reference lift its object? At sigma = 0.
- `edit_vs_sigma(task, edit, sigmas, episodes)`: how a searched edit's open-loop success falls with the pose
  noise sigma, with the robot at the env's fixed start pose or pre-positioned at the moved (object-centric)
  reference's first frame; plus the moved references' IK error and largest per-frame arm step.
- `reach(task, reference, grid)`: can the arm follow the reference moved with the object over the pose range? The
  arm IK error of the moved reference (adadex.retarget.edit.transform_reference) at each pose of a grid over the
  range (x, y, yaw at -1, 0, +1 of P_max / Theta_max for grid 3), before the grasp and overall. Kinematics only.

The first two replay in the edit search's env (`search_env`: one CPU sub-env, sparse reward, EnvSpec defaults), with
fixed reset seeds, and every line carries its commit, command, machine and reference hash.

    python -m adadex.algos.edit_diagnosis squeeze [--tasks ...] [--squeeze 0 0.4 0.8 1.2] [--episodes 3] --out F.jsonl
    python -m adadex.algos.edit_diagnosis sigma TASK EDIT [--sigmas 0 0.25 0.5 1] [--episodes 20] --out F.jsonl
    python -m adadex.algos.edit_diagnosis reach [--tasks ...] [--reference v4] [--grid 3] [--grasp-yaw DEG ...] --out F.jsonl

(EDIT: a search's metrics.json or edit.json, or a JSON object of ReferenceEdit fields.)
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

SQUEEZE_SEED0 = 2000  # reset seeds of the squeeze diagnosis' episodes: 2000, 2001, ...
SIGMA_SEED0 = 800_000_000  # ... and of the edit-vs-sigma diagnosis'


def _provenance(ref) -> dict:
    from adadex.provenance import git_commit, machine

    return {"git_commit": git_commit(), "machine": machine(), "reference_hash": ref.content_hash()}


def squeeze_only(task: str, squeezes=(0.0, 0.4, 0.8, 1.2), episodes: int = 3, progress=None) -> list[dict]:
    """One line per squeeze (rad): success rate and mean max lift of `episodes` fixed-pose replays."""
    from adadex.algos.edit_search import search_env
    from adadex.envs import EnvSpec
    from adadex.envs.replay import replay_reference
    from adadex.retarget import load_reference
    from adadex.retarget.edit import ReferenceEdit, edit_reference

    ref = load_reference(task)
    prov = _provenance(ref)
    spec = EnvSpec(task)
    env = search_env(spec, 0)
    lines = []
    try:
        for sq in squeezes:
            edited = edit_reference(ref, ReferenceEdit(squeeze=float(sq)))
            res = []
            for ep in range(int(episodes)):
                env.reset(seed=SQUEEZE_SEED0 + ep)
                res.append(replay_reference(env, edited, spec.horizon))
            line = {"diagnosis": "squeeze_only", "env": task, "squeeze_rad": float(sq), "sigma": 0.0,
                    "episodes": int(episodes), "success_rate": float(np.mean([r.success for r in res])),
                    "mean_max_lift_m": round(float(np.mean([r.max_lift for r in res])), 4), **prov}
            lines.append(line)
            if progress is not None:
                progress(line)
    finally:
        env.close()
    return lines


def edit_vs_sigma(task: str, edit, sigmas=(0.0, 0.25, 0.5, 1.0), episodes: int = 20, progress=None,
                  reference: str | None = None, start_check: str = "redraw") -> list[dict]:
    """One line per (sigma, start): open-loop success of the object-centric edited reference, the moved
    references' max IK error (mm) and max per-frame arm step (rad) beside the arm's action bound. `reference` as
    env.reference reads it (default the shipped one); start_check "count" keeps every drawn pose (the whole
    range), "redraw" draws again a pose whose object starts inside the robot's (unmoved) start."""
    from adadex.algos.edit_search import search_env
    from adadex.envs import EnvSpec
    from adadex.envs.agent import ARM_DELTA
    from adadex.envs.replay import replay_reference
    from adadex.retarget import load_reference
    from adadex.retarget.edit import edit_reference, load_edit, object_shift, transform_reference
    from adadex.run_config import reference_file

    path = reference_file(task, reference)
    base = load_reference(task if path is None else path)
    ref = edit_reference(base, load_edit(edit)[0])
    prov = _provenance(base)
    spec = EnvSpec(task, reference=path, kwargs={"start_check": start_check})
    env = search_env(spec, 0)
    u = env.unwrapped
    lines = []
    try:
        for sigma in sigmas:
            for start in ("fixed", "moved"):
                u.set_pose_noise(float(sigma))
                succ, ik, step = [], [], []
                for ep in range(int(episodes)):
                    env.reset(seed=SIGMA_SEED0 + ep)
                    dxy, yaw = object_shift(ref, u.obj_init_pose[0].numpy().astype(np.float64))
                    moved = transform_reference(ref, dxy, yaw)
                    if start == "moved":  # the robot pre-positioned at the moved reference's first frame
                        u.place_robot(moved.qpos[0])
                    succ.append(replay_reference(env, moved, spec.horizon).success)
                    ik.append(float(moved.ik_err_pos.max()))
                    step.append(float(np.abs(np.diff(moved.qpos[:, :7], axis=0)).max()))
                line = {"diagnosis": "edit_vs_sigma", "env": task, "edit": edit if isinstance(edit, str) else dict(edit),
                        "reference": reference or "shipped", "start_check": start_check,
                        "sigma": float(sigma), "start": start, "episodes": int(episodes),
                        "success_rate": float(np.mean(succ)), "max_ik_err_mm": round(1e3 * max(ik), 4),
                        "max_arm_step_rad_per_frame": round(max(step), 3), "arm_action_bound_rad_per_step": ARM_DELTA,
                        **prov}
                lines.append(line)
                if progress is not None:
                    progress(line)
    finally:
        env.close()
    return lines


REACH_TOL_MM = 5.0  # a moved frame whose hand-base IK misses its target by more than this is out of the arm's reach


def reach(task: str, reference: str | None = None, grid: int = 3, grasp_yaw_deg: float = 0.0, progress=None) -> list[dict]:
    """One line per grid pose (dx, dy, yaw over the curriculum's range at sigma = 1) and one summary line: the
    moved reference's largest hand-base IK error (mm) up to its pre-grasp frame and over all frames, and how many
    frames miss by more than REACH_TOL_MM. `reference`: None (the shipped one), a version name (v1, v2, v4) or a
    path, as env.reference; `grasp_yaw_deg` != 0 first turns its grasp about the object's vertical axis (the edit's
    grasp_yaw), to ask whether another turn of the same grasp would be in reach."""
    from adadex.envs.spec import POS_NOISE_MAX, YAW_NOISE_MAX_DEG
    from adadex.retarget import load_reference
    from adadex.retarget.edit import ReferenceEdit, edit_reference, transform_reference
    from adadex.run_config import reference_file

    if grid < 2:
        raise ValueError(f"reach: --grid must be >= 2 (points per axis), got {grid}")
    label = reference or "shipped"  # as given (a version name stays a name: the lines carry no machine path)
    path = reference_file(task, reference)
    ref = load_reference(task if path is None else path)
    prov = _provenance(ref)
    if grasp_yaw_deg:
        ref = edit_reference(ref, ReferenceEdit(grasp_yaw=float(np.radians(grasp_yaw_deg))))
    k = ref.pregrasp_index
    u = np.linspace(-1.0, 1.0, int(grid))
    lines, out_of_reach = [], 0
    for fx in u:
        for fy in u:
            for fyaw in u:
                dxy = np.array([fx, fy]) * POS_NOISE_MAX
                moved = transform_reference(ref, dxy, float(np.radians(fyaw * YAW_NOISE_MAX_DEG)))
                err = 1e3 * np.asarray(moved.ik_err_pos)
                pre = float(err[: k + 1].max())
                out_of_reach += pre > REACH_TOL_MM
                line = {"diagnosis": "reach", "env": task, "reference": label, "grasp_yaw_deg": float(grasp_yaw_deg),
                        "dx_m": round(float(dxy[0]), 4), "dy_m": round(float(dxy[1]), 4),
                        "yaw_deg": round(float(fyaw * YAW_NOISE_MAX_DEG), 2),
                        "pregrasp_max_ik_err_mm": round(pre, 3), "max_ik_err_mm": round(float(err.max()), 3),
                        "frames_over_tol": int((err > REACH_TOL_MM).sum()), "frames": int(len(err)), **prov}
                lines.append(line)
                if progress is not None:
                    progress(line)
    summary = {"diagnosis": "reach_summary", "env": task, "reference": label, "grasp_yaw_deg": float(grasp_yaw_deg),
               "grid": int(grid),
               "poses": len(lines), "poses_out_of_reach_before_grasp": int(out_of_reach), "tol_mm": REACH_TOL_MM, **prov}
    lines.append(summary)
    if progress is not None:
        progress(summary)
    return lines


def main(argv: list[str] | None = None) -> int:
    from adadex.envs import ENV_TASKS, TASKS
    from adadex.io import write_jsonl_atomic

    ap = argparse.ArgumentParser(prog="python -m adadex.algos.edit_diagnosis", description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    sq = sub.add_parser("squeeze", help="a squeeze alone vs the open-loop replay's lift (sigma 0)")
    sq.add_argument("--tasks", nargs="*", default=list(ENV_TASKS))
    sq.add_argument("--squeeze", nargs="*", type=float, default=[0.0, 0.4, 0.8, 1.2])
    sq.add_argument("--episodes", type=int, default=3)
    sq.add_argument("--out", type=Path, required=True)
    sg = sub.add_parser("sigma", help="a searched edit's open-loop success vs sigma")
    sg.add_argument("task")
    sg.add_argument("edit", help="a search's metrics.json / edit.json, or a JSON object of ReferenceEdit fields")
    sg.add_argument("--sigmas", nargs="*", type=float, default=[0.0, 0.25, 0.5, 1.0])
    sg.add_argument("--episodes", type=int, default=20)
    sg.add_argument("--reference", default=None, help="env.reference: a version name (v1, v2, v4) or a path; "
                    "default the shipped one")
    sg.add_argument("--start-check", choices=("redraw", "count"), default="redraw",
                    help="count: no pose drawn again (the whole range); redraw (default): as the edit search's env")
    sg.add_argument("--out", type=Path, required=True)
    rc = sub.add_parser("reach", help="the arm IK error of the reference moved over the pose range (kinematics)")
    rc.add_argument("--tasks", nargs="*", default=list(ENV_TASKS))
    rc.add_argument("--reference", default=None, help="env.reference: a version name (v1, v2, v4) or a path; "
                    "default the shipped one")
    rc.add_argument("--grid", type=int, default=3, help="points per axis of the (x, y, yaw) grid over the range")
    rc.add_argument("--grasp-yaw", type=float, nargs="*", default=[0.0], metavar="DEG",
                    help="turn the grasp about the object's vertical axis by each of these angles first (deg)")
    rc.add_argument("--out", type=Path, required=True)
    a = ap.parse_args(argv)
    argv_line = "python -m adadex.algos.edit_diagnosis " + " ".join(sys.argv[1:] if argv is None else argv)

    def show(line: dict) -> None:
        print(json.dumps({k: v for k, v in line.items() if k != "machine"}), flush=True)

    tasks = a.tasks if a.cmd in ("squeeze", "reach") else [a.task]
    unknown = [t for t in tasks if t not in TASKS]
    if unknown:
        print(f"diagnosis: unknown task(s) {unknown}; known: {', '.join(TASKS)}", file=sys.stderr)
        return 2
    try:
        if a.cmd == "squeeze":
            lines = [ln for t in tasks for ln in squeeze_only(t, a.squeeze, a.episodes, show)]
        elif a.cmd == "reach":
            lines = [ln for t in tasks for gy in a.grasp_yaw for ln in reach(t, a.reference, a.grid, gy, show)]
        else:
            edit = a.edit
            if edit.lstrip().startswith("{"):
                edit = json.loads(edit)
            lines = edit_vs_sigma(a.task, edit, a.sigmas, a.episodes, show, a.reference, a.start_check)
    except (OSError, ValueError) as e:
        print(f"diagnosis: {str(e).splitlines()[0]}", file=sys.stderr)
        return 2
    write_jsonl_atomic(a.out, [{**ln, "command": argv_line} for ln in lines])
    print(f"wrote {len(lines)} lines to {a.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
