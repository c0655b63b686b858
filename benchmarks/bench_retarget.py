"""Retargeting throughput on the shipped demos (hand retargeting + arm IK + smoothing, one core).

Prints one JSON line: {"bench": "retarget", "frames", "seconds", "seconds_per_100_frames",
"mean_fingertip_err_mm", "max_ik_err_mm", "max_ik_err_deg", "demos"}. Builds in memory (no cache).
"""

import os

for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[_v] = "1"

import json  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402


def main() -> int:
    try:
        import torch

        torch.set_num_threads(1)
    except ImportError:
        pass
    from adadex.demos.human_demo import HumanDemo
    from adadex.retarget.build import build_reference, demo_names, demo_path
    from adadex.retarget.kinematics import robot_kinematics

    names = [n for n in demo_names() if demo_path(n).exists()]
    demos = [HumanDemo.load(demo_path(n)) for n in names]
    source = "shipped"
    if not demos:  # no shipped files yet: the synthetic generator in memory
        from adadex.demos.synthetic import DEMO_NAMES, generate_demo

        demos = [generate_demo(n) for n in DEMO_NAMES]
        source = "generated"
    robot_kinematics()  # model loading is not retargeting work
    t0 = time.perf_counter()
    refs = [build_reference(d) for d in demos]
    dt = time.perf_counter() - t0
    frames = sum(r.num_frames for r in refs)
    tip = np.concatenate([r.fingertip_err for r in refs])
    print(json.dumps({
        "bench": "retarget",
        "frames": frames,
        "seconds": round(dt, 3),
        "seconds_per_100_frames": round(100.0 * dt / frames, 3),
        "mean_fingertip_err_mm": round(1e3 * float(tip.mean()), 2),
        "max_ik_err_mm": round(1e3 * max(float(r.ik_err_pos.max()) for r in refs), 3),
        "max_ik_err_deg": round(max(float(np.degrees(r.ik_err_rot.max())) for r in refs), 3),
        "demos": len(refs),
        "demo_source": source,
    }))
    return 0


if __name__ == "__main__":
    sys.exit(main())
