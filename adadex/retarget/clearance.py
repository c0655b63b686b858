"""Palm clearance: keep the robot palm out of the object while the fingertips reach the human contacts.

The Ability palm (links `base` and `thumb_base`, rigid with the hand base) is thicker than a human palm
and its thumb base sticks out; a hand placed only by fingertip matching pushes the object before the
fingers close. Points sampled on the palm's collision meshes (mani-skill's URDF) are tested against the
object's stand-in surface (adadex.objects.object_sdf); the hand base is moved back along the surface
normal until every point clears by a margin.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from adadex.objects import ObjectSpec, surface_normal, world_sdf
from adadex.optional import optional_import
from adadex.robot import HAND_BASE_LINK, urdf_path

pin = optional_import("pinocchio", "building robot references (retargeting)", "pin")

PALM_LINKS = ("base", "thumb_base")
PALM_MESHES = {"base": "../ability_hand/meshes/collision/wristmesh_C.obj",
               "thumb_base": "../ability_hand/meshes/collision/FB_palm_ref_MIR.obj"}


@lru_cache(maxsize=1)
def palm_points_in_base(max_points: int = 400) -> np.ndarray:
    """[N, 3] points on the palm's collision meshes in the hand base frame (deterministic subsample)."""
    import trimesh

    from adadex.retarget.kinematics import robot_kinematics

    k = robot_kinematics()
    hm, hd = k.hand_model, k.hand_data
    pin.framesForwardKinematics(hm, hd, pin.neutral(hm))
    base = hd.oMf[hm.getFrameId(HAND_BASE_LINK)]
    pts = []
    for link in PALM_LINKS:
        mesh = trimesh.load(urdf_path().parent / PALM_MESHES[link], force="mesh")
        v = np.asarray(mesh.vertices, dtype=np.float64)
        step = max(1, len(v) // (max_points // len(PALM_LINKS)))
        link_in_base = base.inverse() * hd.oMf[hm.getFrameId(link)]
        pts.append(v[::step] @ link_in_base.rotation.T + link_in_base.translation)
    return np.concatenate(pts)


def palm_clearance(base_pos: np.ndarray, base_rot: np.ndarray, spec: ObjectSpec, obj_rot: np.ndarray,
                   obj_pos: np.ndarray) -> tuple[float, np.ndarray]:
    """(smallest signed distance of the palm points to the object surface, the world point where it is)."""
    p = palm_points_in_base() @ base_rot.T + base_pos
    sd = world_sdf(spec, obj_rot, obj_pos, p)
    i = int(np.argmin(sd))
    return float(sd[i]), p[i]


def clear_palm(base_pos: np.ndarray, base_rot: np.ndarray, spec: ObjectSpec, obj_rot: np.ndarray,
               obj_pos: np.ndarray, margin: float, iters: int = 30) -> np.ndarray:
    """World translation [3] to add to every hand base pose of [F] frames so that the palm clears the
    object by `margin` (m) on all of them; zeros when it already does."""
    shift = np.zeros(3)
    for _ in range(iters):
        worst, where, f_worst = np.inf, None, 0
        for f in range(len(base_pos)):
            sd, p = palm_clearance(base_pos[f] + shift, base_rot[f], spec, obj_rot[f], obj_pos[f])
            if sd < worst:
                worst, where, f_worst = sd, p, f
        if worst >= margin - 1e-4:
            break
        shift = shift + (margin - worst + 5e-4) * surface_normal(spec, obj_rot[f_worst], obj_pos[f_worst], where)
    return shift
