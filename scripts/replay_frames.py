"""A strip of frames from the open-loop replay of a task's reference (needs a render device; lavapipe on CPU).

    python scripts/replay_frames.py mustard_pose1 --steps 0 24 40 70 --out docs/figures/replay_mustard_pose1_v2.png

The replay is the bench's (adadex.envs.replay.replay_trace: the reference through the delta-action
interface, PD lead included); each tile is the env's human-view camera after that control step, with the
step, the object lift and the digits touching written under it.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

DIGITS = ("thumb", "index", "middle", "ring", "pinky")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("task")
    ap.add_argument("--steps", nargs="+", type=int, default=[0, 24, 40, 70])
    ap.add_argument("--seed", type=int, default=1000)
    ap.add_argument("--out", type=Path, required=True)
    args = ap.parse_args()
    from adadex.envs import TASKS

    if args.task not in TASKS:
        print(f"error: unknown task {args.task!r}; known: {', '.join(TASKS)}", file=sys.stderr)
        raise SystemExit(2)
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from adadex.envs import make_env
    from adadex.envs.replay import replay_trace
    from adadex.envs.tasks import render_camera_image
    from adadex.retarget import load_reference

    ref = load_reference(args.task)
    env = make_env(args.task, reference=ref, render_mode="rgb_array")
    env.reset(seed=args.seed)
    tiles, labels = [], []
    if 0 in args.steps:
        tiles.append(render_camera_image(env))
        labels.append("start")

    def grab(t: int, info, done: bool) -> None:
        if t + 1 in args.steps or (done and bool(info["success"][0])):
            touching = [d for d, c in zip(DIGITS, info["contacts"][0].tolist()) if c]
            tiles.append(render_camera_image(env))
            labels.append(f"step {t + 1}: lift {100 * float(info['obj_lift'][0]):.1f} cm\n"
                          f"touching: {', '.join(touching) or 'none'}" + (" (success)" if bool(info["success"][0]) else ""))

    replay_trace(env, ref, env.unwrapped.horizon, on_step=grab)
    env.close()
    fig, axes = plt.subplots(1, len(tiles), figsize=(3.2 * len(tiles), 3.6))
    for ax, img, lab in zip(np.atleast_1d(axes), tiles, labels):
        ax.imshow(img[60:420, 40:470])
        ax.set_title(lab, fontsize=8)
        ax.axis("off")
    fig.suptitle(f"{args.task}: open-loop replay of the version-2 reference (sigma 0, seed {args.seed})", fontsize=9)
    fig.tight_layout()
    args.out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.out, dpi=100, metadata={"Software": None})
    print(args.out)


if __name__ == "__main__":
    main()
