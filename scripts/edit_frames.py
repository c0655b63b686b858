"""Frames of the searched, object-centric reference replayed open loop (a picture for docs/beyond_paper.md).

    python scripts/edit_frames.py mustard_pose1 results/beyond/demo_edit_oc/mustard_pose1/seed_0/metrics.json \
        --sigma 1 --seed 3 --out docs/figures/beyond_edit_mustard_pose1.png
"""

from __future__ import annotations

import argparse

import numpy as np


def main() -> None:
    from PIL import Image

    from adadex.envs.registry import reference_schedule
    from adadex.envs.tasks import make_env, render_camera_image
    from adadex.retarget import load_reference
    from adadex.retarget.edit import edit_reference, load_edit, object_shift, transform_reference
    from adadex.robot import ACTUATED_JOINTS, REFERENCE_JOINTS

    ap = argparse.ArgumentParser()
    ap.add_argument("task")
    ap.add_argument("edit", help="a search's metrics.json (or 'none' for the unedited reference)")
    ap.add_argument("--sigma", type=float, default=1.0)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--steps", default="0,25,40,55,79")
    ap.add_argument("--out", required=True)
    a = ap.parse_args()
    ref = load_reference(a.task)
    if a.edit != "none":
        ref = edit_reference(ref, load_edit(a.edit)[0])
    env = make_env(a.task, reference=ref, horizon=80, render_mode="rgb_array")
    u = env.unwrapped
    u.set_pose_noise(a.sigma)
    env.reset(seed=a.seed)
    dxy, yaw = object_shift(ref, u.obj_init_pose[0].numpy().astype(np.float64))
    moved = transform_reference(ref, dxy, yaw)
    idx = [REFERENCE_JOINTS.index(j) for j in ACTUATED_JOINTS]
    sched = reference_schedule(moved, 80)
    lo, hi = env.action_space.low, env.action_space.high
    want = {int(s) for s in a.steps.split(",")}
    frames, lift = [], 0.0
    for t in range(80):
        act = np.clip(moved.qpos[sched[t], idx] - u.agent.actuated_targets()[0].numpy(), lo, hi)
        _, _, term, _, info = env.step(act.astype(np.float32))
        lift = max(lift, float(info["obj_lift"][0]))
        if t in want or bool(term[0]):
            frames.append(render_camera_image(env)[60:400, 40:472])
        if bool(term[0]):
            break
    Image.fromarray(np.concatenate(frames, 1)).save(a.out)
    print(f"{a.out}: {len(frames)} frames, max lift {lift:.3f} m, success {bool(info['success'][0])}")


if __name__ == "__main__":
    main()
