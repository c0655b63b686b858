"""Is a demonstration a grasp? Geometric checks of a `HumanDemo` against its object's stand-in surface.

A DexYCB demonstration is a human lifting the object: the thumb and at least two fingers on (a few mm
inside, in the MANO fit) the surface at the grasp, and the object moving rigidly with the hand during the
lift. `check_grasp` measures exactly that, for synthetic and DexYCB demos alike (the surface is the
project's primitive stand-in, adadex.objects.object_sdf).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from adadex.demos.human_demo import DemoError, HumanDemo
from adadex.geometry import quat_to_matrix_np
from adadex.objects import OBJECTS, object_spec_for, world_sdf

DIGITS = ("thumb", "index", "middle", "ring", "little")
# keypoints of each digit's two distal bones (MANO order): the part that touches in a grasp
DISTAL_CHAINS = {"thumb": (2, 3, 4), "index": (6, 7, 8), "middle": (10, 11, 12), "ring": (14, 15, 16), "little": (18, 19, 20)}
# Thresholds below are project choices (the paper validates no demonstration).
TOUCH_TOL = 0.001  # m: a digit touches when its distal chain comes within this of the surface
MAX_PENETRATION = 0.015  # m: deeper than this is not a plausible MANO fit (the generator caps 12 mm before jitter)
MAX_FOLLOW_ERR = 0.003  # m: RMS wander of the object position in the wrist frame during the lift (capture jitter)
MIN_LIFT = 0.20  # m


@dataclass
class GraspCheck:
    grasp_frame: int
    touching: list[str]  # digits touching at the grasp frame
    max_penetration_mm: float  # deepest hand point inside the object over the whole demo
    follow_err_mm: float  # RMS wander of the object position in the wrist frame over the lift
    lift_m: float
    problems: list[str]

    @property
    def valid(self) -> bool:
        return not self.problems

    def as_dict(self) -> dict:
        return {**asdict(self), "valid": self.valid}


def grasp_frame(demo: HumanDemo) -> int:
    """Provenance "grasp_frame" (synthetic demos) or the last frame before the object starts to rise."""
    if "grasp_frame" in demo.provenance:
        return int(demo.provenance["grasp_frame"])
    rise = np.nonzero(demo.object_pose[:, 2] - demo.object_pose[0, 2] > 0.005)[0]
    return int(max(rise[0] - 1, 0)) if rise.size else demo.num_frames - 1


def check_grasp(demo: HumanDemo) -> GraspCheck:
    """Measure the demo's grasp (see the module docstring); `problems` lists each failed condition."""
    obj = object_spec_for(demo.object_id)
    if obj is None:
        raise DemoError(f"demo {demo.name!r}: unknown object {demo.object_id!r}; known: {', '.join(OBJECTS)}")
    R, p = quat_to_matrix_np(demo.object_pose[:, 3:]), demo.object_pose[:, :3]
    g = grasp_frame(demo)
    touching = []
    for d in DIGITS:
        chain = demo.keypoints[g, list(DISTAL_CHAINS[d])]
        pts = np.concatenate([chain, 0.5 * (chain[1:] + chain[:-1])])
        if float(np.min(world_sdf(obj, R[g], p[g], pts))) <= TOUCH_TOL:
            touching.append(d)
    pen = max(float(-np.min(world_sdf(obj, R[t], p[t], demo.keypoints[t]))) for t in range(demo.num_frames))
    lift0 = g + 1
    wr = quat_to_matrix_np(demo.wrist_quat[lift0:])
    rel = np.einsum("tji,tj->ti", wr, p[lift0:] - demo.wrist[lift0:])
    follow = float(np.sqrt(np.mean(np.sum((rel - rel.mean(axis=0)) ** 2, axis=1)))) if len(rel) else 0.0
    lift = float(p[-1, 2] - p[0, 2])
    problems = []
    if "thumb" not in touching:
        problems.append("the thumb does not touch the object at the grasp frame")
    if len([d for d in touching if d != "thumb"]) < 2:
        problems.append(f"fewer than 2 fingers touch at the grasp frame ({', '.join(touching) or 'none'})")
    if pen > MAX_PENETRATION:
        problems.append(f"a hand point goes {1e3 * pen:.1f} mm into the object (> {1e3 * MAX_PENETRATION:.0f} mm)")
    if follow > MAX_FOLLOW_ERR:
        problems.append(f"the object moves {1e3 * follow:.1f} mm relative to the hand during the lift")
    if lift < MIN_LIFT:
        problems.append(f"the object rises {lift:.3f} m (< {MIN_LIFT} m)")
    return GraspCheck(g, touching, round(1e3 * max(pen, 0.0), 2), round(1e3 * follow, 2), round(lift, 4), problems)
