"""Write a copy of a task's robot reference with its first frames dropped, so the reference reaches its lift sooner.

A probe of how the paper's method learns, not a reference version: the env reads the file through
`env.reference=<path>` and records its content hash. The robot then starts at the first kept frame (closer to the
object), the pre-grasp index moves with the cut, and every per-frame array is cut alike.

    python scripts/trim_reference.py mustard_pose1 --lift-at-s 1.73 --out /work/runs/refs/mustard_pose1_trim.npz

--lift-at-s S drops as many frames as put the object's first 1 cm rise (the reference's lift onset) at S seconds;
--drop-s S drops the first S seconds instead. Prints one JSON line: frames kept and dropped, the onset before and
after; with --replay,
whether the cut reference still lifts and holds its object open-loop.
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from adadex.retarget import load_reference  # noqa: E402
from adadex.retarget.reference import RobotReference  # noqa: E402

PER_FRAME = ("qpos", "fingertip_rel_obj", "hand_base_pose", "object_pose", "fingertip_err", "ik_err_pos", "ik_err_rot")


def lift_onset_frame(ref: RobotReference) -> int:
    """RobotReference.lift_onset_frame (its object 1 cm up); one line and an exit where it never lifts."""
    onset = ref.lift_onset_frame()
    if onset is None:
        raise SystemExit(f"trim_reference: reference {ref.name!r} never lifts its object 0.01 m")
    return onset


def trim(ref: RobotReference, drop: int) -> RobotReference:
    """`ref` without its first `drop` frames (which must all lie before the pre-grasp frame)."""
    if not 0 <= drop <= ref.pregrasp_index:
        raise SystemExit(f"trim_reference: can drop 0..{ref.pregrasp_index} frames (the pre-grasp frame stays), "
                         f"asked {drop}")
    arrays = {k: np.asarray(getattr(ref, k))[drop:] for k in PER_FRAME}
    prov = dict(ref.provenance, trimmed={"dropped_frames": drop, "from_hash": ref.content_hash()})
    return dataclasses.replace(ref, **arrays, pregrasp_index=ref.pregrasp_index - drop, provenance=prov)


def replay_check(task: str, ref: RobotReference) -> dict:
    """The cut reference replayed open-loop at the task's fixed pose over the env's full horizon."""
    from adadex.envs.replay import replay_reference
    from adadex.envs.tasks import make_env

    env = make_env(task, reference=ref)
    env.reset(seed=0)
    res = replay_reference(env, ref, env.unwrapped.horizon, full_horizon=True)
    env.close()
    return {"replay_lifted": res.success, "replay_held": res.held, "replay_max_lift_m": round(res.max_lift, 4),
            "replay_pregrasp_tip_err_m": round(res.pregrasp_tip_err, 4)}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("task", help="a task name (the env's reference, adadex.retarget.load_reference) or a .npz path")
    how = ap.add_mutually_exclusive_group(required=True)
    how.add_argument("--lift-at-s", type=float, help="the lift onset at this time (s) after the cut")
    how.add_argument("--drop-s", type=float, help="drop the first this many seconds")
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--replay", action="store_true", help="replay the cut reference open-loop at the fixed pose "
                    "(full horizon) and report whether it lifts and holds")
    a = ap.parse_args()
    ref = load_reference(a.task)
    onset = lift_onset_frame(ref)
    if a.lift_at_s is not None:
        drop = onset - int(round(a.lift_at_s * ref.fps))
    else:
        drop = int(round(a.drop_s * ref.fps))
    out = trim(ref, drop)
    out.save(a.out)
    replay = replay_check(a.task, out) if a.replay else {}
    print(json.dumps({"task": a.task, "out": str(a.out), "fps": ref.fps, "dropped_frames": drop,
                      "frames": out.num_frames, "onset_s_before": round(onset / ref.fps, 3),
                      "onset_s_after": round(lift_onset_frame(out) / ref.fps, 3),
                      "onset_fraction_after": round(lift_onset_frame(out) / (out.num_frames - 1), 3),
                      "content_hash": out.content_hash(), **replay}))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
