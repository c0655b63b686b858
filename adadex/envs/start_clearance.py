"""The robot's start clear of the whole pose range: choose each task's pre-approach, count what still starts inside.

    python -m adadex.envs.start_clearance [TASK ...] [--poses 1000] [--out results/start_clearance/preapproach.json]

For each task: the smallest move of the start (adadex.retarget.preapproach: back from the object and up) whose
robot keeps `clearance` from the object at every pose of a grid over the sigma = 1 range (corners, edge middles,
yaw at -1, -1/2, 0, 1/2, 1 of its range), measured by the env's one-step contact probe (start_separation); the
pre-approach reference built from it is written to adadex/data/references_preapproach/<task>.npz. Then the check
that counts: `--poses` random initial poses at sigma = 1 through the env's own reset with start_check="count"
(no redraw), the violations (object > 1 mm inside the robot) reported, 0 expected; and the open-loop replay at the
reference's own pose and a +-3 mm grid around it, beside the shipped reference's, so the segment does not cost the
grasp. The report (JSON) names the settings and, per task, the commit; run for some tasks, it keeps the others'
rows. [ours]
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np
import torch

from adadex.envs.spec import HORIZON

PREAPPROACH_DIR = Path(__file__).resolve().parents[1] / "data" / "references_preapproach"
DEFAULT_OUT = "results/start_clearance/preapproach.json"
# fractions of the position range (5 cm at sigma = 1): a 5 x 5 grid of +-3 mm around the reference's pose
REPLAY_JITTER = tuple(round(v, 3) for v in np.linspace(-0.06, 0.06, 5))


def place_object(u, fx: float, fy: float, fyaw: float) -> None:
    """Put the object of env `u` (unwrapped, one sub-env) at the reference's pose moved by fractions (fx, fy, fyaw)
    of the sigma = 1 range, at rest on the table, as the env's reset does."""
    u._set_object(u.pose_in_range(torch.tensor([[fx, fy, fyaw]], dtype=torch.float32), torch.ones(1)))


def grid_separation(u, q17: np.ndarray, s) -> float:
    """The smallest robot-object distance (m) over the grid poses of `s` with the robot at `q17` (one PhysX step
    each, the robot and the object put back before each)."""
    qs = u.agent.qpos17_to_sapien(torch.tensor(np.asarray(q17), dtype=torch.float32))[None]
    worst = np.inf
    for fx in s.grid_xy:
        for fy in s.grid_xy:
            for fyaw in s.grid_yaw:
                u.agent.reset(qs)
                place_object(u, fx, fy, fyaw)
                worst = min(worst, u.start_separation())
    return float(worst)


def choose_preapproach(u, ref, s):
    """(the pre-approach reference, its report) for env `u`'s reference `ref`: the move of smallest largest
    arm-joint change that clears the grid by s.clearance and stays within the speed limit. ValueError (one line)
    when none of s.backs x s.lifts does."""
    from adadex.retarget.preapproach import offset_vector, prepend_preapproach, start_arm
    from adadex.retarget.reference import ReferenceError

    cands = []
    for back in s.backs:
        for lift in s.lifts:
            off = offset_vector(ref, back, lift)
            q, ep, er = start_arm(ref, off)
            if ep <= 2e-3 and er <= 0.02:
                cands.append((float(np.abs(q - ref.qpos[0, :7]).max()), back, lift, off, q))
    cands.sort(key=lambda c: (c[0], c[1] + c[2]))
    sep0 = grid_separation(u, ref.qpos[0], s)
    tried = 0
    for dq, back, lift, off, q in cands:
        q17 = ref.qpos[0].copy()
        q17[:7] = q
        tried += 1
        sep = grid_separation(u, q17, s)
        if sep < s.clearance:
            continue
        report = {"back_m": back, "lift_m": lift, "max_joint_change_rad": round(dq, 4),
                  "grid_min_separation_m": round(sep, 4), "frame0_grid_min_separation_m": round(sep0, 4),
                  "candidates_tried": tried}
        try:
            return prepend_preapproach(ref, off, s, report=report), report
        except ReferenceError:
            continue  # too fast or unreachable: the next larger move
    raise ValueError(f"{ref.name}: no pre-approach move of backs {s.backs} x lifts {s.lifts} clears the range's grid "
                     f"by {s.clearance} m within {s.steps} steps")


def count_violations(task: str, ref, poses: int, seed: int) -> tuple[int, float]:
    """(violations, seconds): `poses` resets at sigma = 1 of `task` with `ref`, start_check="count"."""
    from adadex.envs.tasks import make_env

    env = make_env(task, reference=ref, start_check="count")
    try:
        u = env.unwrapped
        u.set_pose_noise(1.0)
        t0 = time.time()
        env.reset(seed=seed)
        for _ in range(poses - 1):
            env.reset()
        return int(u.start_violations_total), time.time() - t0
    finally:
        env.close()


def replay_check(task: str, ref, horizon: int, jitter: tuple[float, ...] = REPLAY_JITTER) -> dict:
    """The open-loop replay run to the horizon at the reference's own pose and at the xy grid `jitter` x `jitter`
    (fractions of the sigma = 1 position range) around it: an open-loop grasp is chaotic at the mm scale (a 2 mm
    push of the box flips cracker_pose1's thumb-and-pinky lift), so one replay cannot say whether a segment costs
    the grasp; the grid's held count can."""
    from adadex.envs.replay import replay_reference
    from adadex.envs.tasks import make_env

    env = make_env(task, reference=ref, horizon=horizon)
    centre, lifted, held = None, 0, 0
    try:
        for fx in jitter:
            for fy in jitter:
                env.reset(seed=0)
                place_object(env.unwrapped, fx, fy, 0.0)
                r = replay_reference(env, ref, horizon, full_horizon=True)
                lifted, held = lifted + bool(r.success), held + bool(r.held)
                if fx == 0 and fy == 0:
                    centre = {"lifted": r.success, "held": r.held, "max_lift_m": round(float(r.max_lift), 4)}
    finally:
        env.close()
    return {**(centre or {}), "grid_poses": len(jitter) ** 2, "grid_lifted": lifted, "grid_held": held}


def build(task: str, s, poses: int, seed: int, out_dir: Path = PREAPPROACH_DIR) -> dict:
    """Choose, write and check `task`'s pre-approach reference; returns its report."""
    from adadex.envs.tasks import make_env
    from adadex.retarget import load_reference

    base = load_reference(task)
    env = make_env(task, reference=base)
    try:
        env.reset(seed=seed)
        ref, report = choose_preapproach(env.unwrapped, base, s)
    finally:
        env.close()
    out_dir.mkdir(parents=True, exist_ok=True)
    ref.save(out_dir / f"{task}.npz")
    violations, secs = count_violations(task, ref, poses, seed) if poses else (None, 0.0)
    base_violations, _ = count_violations(task, base, poses, seed) if poses else (None, 0.0)
    return {"task": task, **report, "steps": s.steps, "reference_hash": ref.content_hash(),
            "base_reference_hash": base.content_hash(), "poses": poses, "pose_seed": seed,
            "violations": violations, "violations_without": base_violations, "count_s": round(secs, 1),
            "replay": replay_check(task, ref, HORIZON + s.steps), "replay_without": replay_check(task, base, HORIZON)}


def _kept_rows(out: Path, redone: set[str], settings: dict) -> list[dict]:
    """The rows of an existing report at `out` for the tasks not redone now, each with the commit, dirty flag and
    machine that made it (older reports name them once, at the top), so a report can be refreshed task by task.
    A report made with other settings is not merged: ValueError."""
    if not out.is_file():
        return []
    old = json.loads(out.read_text())
    if old.get("settings") != json.loads(json.dumps(settings)):
        raise ValueError(f"{out} was made with other pre-approach settings: write this report elsewhere (--out)")
    top = {k: old.get(k) for k in ("commit", "dirty", "machine")}
    return [{**top, **r} for r in old.get("tasks", []) if r.get("task") not in redone]


def main(argv: list[str] | None = None) -> int:
    from adadex.envs.registry import TASKS
    from adadex.provenance import git_commit, is_dirty, machine
    from adadex.retarget.preapproach import PreApproachSettings

    ap = argparse.ArgumentParser(prog="python -m adadex.envs.start_clearance", description=__doc__.splitlines()[0])
    ap.add_argument("tasks", nargs="*", metavar="TASK", help="default: all tasks")
    ap.add_argument("--poses", type=int, default=1000, help="random sigma = 1 poses counted per task (0: none)")
    ap.add_argument("--seed", type=int, default=0, help="seed of the counted poses")
    ap.add_argument("--out", default=DEFAULT_OUT, help="the report (JSON)")
    args = ap.parse_args(argv)
    if args.poses < 0:
        ap.error(f"--poses must be >= 0, got {args.poses}")
    s = PreApproachSettings()
    tasks, rows = args.tasks or list(TASKS), []
    try:
        from tqdm import tqdm

        kept = _kept_rows(Path(args.out), set(tasks), s.as_dict())
        for task in tqdm(tasks, desc="pre-approach", unit="task"):
            rows.append(build(task, s, args.poses, args.seed))
            print(json.dumps(rows[-1]), flush=True)
    except (ValueError, RuntimeError, OSError) as e:
        print(f"error: {str(e).splitlines()[0] if str(e) else type(e).__name__}", file=sys.stderr)
        return 2
    from adadex.io import write_json_atomic

    commit = git_commit()
    here = {"commit": commit, "dirty": is_dirty(commit), "machine": machine()}
    rows = [dict(r, **here) for r in rows]
    write_json_atomic(args.out, {"settings": s.as_dict(), **here, "dirty": any(r["dirty"] for r in kept + rows),
                                 "tasks": sorted(kept + rows, key=lambda r: r["task"])})
    print(json.dumps({"report": args.out}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
