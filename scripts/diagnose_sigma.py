"""Diagnosis: how a searched edit's open-loop success falls with the pose noise sigma, with the robot
starting at the fixed start pose (the env's) or at the moved reference's first frame, plus the IK error
and the largest per-frame arm step of the moved references. One JSON line per row.

    python scripts/diagnose_sigma.py sugar_pose1 results/beyond/demo_edit/sugar_pose1/seed_0/metrics.json \
        --out results/beyond/diagnosis/sugar_pose1_edit_vs_sigma.jsonl
"""

from __future__ import annotations

import argparse
import json

import numpy as np


def main() -> None:
    import torch

    from adadex.envs import EnvSpec
    from adadex.envs.agent import ARM_DELTA
    from adadex.envs.replay import replay_reference
    from adadex.io import write_jsonl_atomic
    from adadex.retarget import load_reference
    from adadex.retarget.edit import edit_reference, load_edit, object_shift, transform_reference
    from adadex.retarget.edit_search import search_env
    from adadex.robot import ACTUATED_JOINTS, REFERENCE_JOINTS

    ap = argparse.ArgumentParser()
    ap.add_argument("task")
    ap.add_argument("edit")
    ap.add_argument("--sigmas", nargs="*", type=float, default=[0.0, 0.25, 0.5, 1.0])
    ap.add_argument("--episodes", type=int, default=20)
    ap.add_argument("--out", required=True)
    a = ap.parse_args()
    ref = edit_reference(load_reference(a.task), load_edit(a.edit)[0])
    env = search_env(EnvSpec(a.task), 0)
    u = env.unwrapped
    idx = [REFERENCE_JOINTS.index(j) for j in ACTUATED_JOINTS]
    lines = []
    for sigma in a.sigmas:
        for start in ("fixed", "moved"):
            u.set_pose_noise(sigma)
            succ, ik, step = [], [], []
            for ep in range(a.episodes):
                env.reset(seed=800_000_000 + ep)
                dxy, yaw = object_shift(ref, u.obj_init_pose[0].numpy().astype(np.float64))
                moved = transform_reference(ref, dxy, yaw)
                if start == "moved":  # the robot pre-positioned at the moved reference's first frame
                    u.agent.reset(u.agent.qpos17_to_sapien(torch.tensor(moved.qpos[0], dtype=torch.float32))[None])
                    u.set_actuated_targets(torch.tensor(moved.qpos[0, idx], dtype=torch.float32)[None])
                succ.append(replay_reference(env, moved, 80).success)
                ik.append(float(moved.ik_err_pos.max()))
                step.append(float(np.abs(np.diff(moved.qpos[:, :7], axis=0)).max()))
            line = {"diagnosis": "edit_vs_sigma", "env": a.task, "edit": a.edit, "sigma": sigma, "start": start,
                    "episodes": a.episodes, "success_rate": float(np.mean(succ)), "max_ik_err_mm": round(1e3 * max(ik), 4),
                    "max_arm_step_rad_per_frame": round(max(step), 3), "arm_action_bound_rad_per_step": ARM_DELTA}
            print(json.dumps(line), flush=True)
            lines.append(line)
    env.close()
    write_jsonl_atomic(a.out, lines)


if __name__ == "__main__":
    main()
