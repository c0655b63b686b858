"""Property: the trajectory-following reward depends only on fingertip poses relative to the object,
so moving object and hand together by any rigid transform leaves it unchanged."""

import math

import numpy as np
import torch
from hypothesis import given, settings
from hypothesis import strategies as st

from adadex.geometry import pose_compose_torch, pose_relative_torch, quat_from_axis_angle_torch
from adadex.retarget.reference import RobotReference
from adadex.rewards import RewardConfig
from adadex.rewards.compose import GraspReward

T = 5


def _reference() -> RobotReference:
    tips = np.zeros((T, 5, 7))
    for k in range(T):
        for i in range(5):
            tips[k, i, :3] = (0.1 * k, 0.02 * i, 0.05)
            tips[k, i, 3:] = (math.cos(0.1 * k), 0.0, 0.0, math.sin(0.1 * k))
    obj = np.tile(np.r_[0.0, 0.0, 0.1, 1.0, 0, 0, 0], (T, 1))
    return RobotReference(
        name="inv", object_id="inv", qpos=np.zeros((T, 17)), fingertip_rel_obj=tips, hand_base_pose=obj.copy(),
        object_pose=obj, pregrasp_index=2, fingertip_err=np.zeros(T), ik_err_pos=np.zeros(T),
        ik_err_rot=np.zeros(T), fps=30.0,
    )


REF = _reference()
unit = st.floats(-1.0, 1.0, allow_nan=False)
vec3 = st.tuples(unit, unit, unit).filter(lambda v: sum(x * x for x in v) > 1e-3)


def _pose(pos, axis, angle) -> torch.Tensor:
    q = quat_from_axis_angle_torch(torch.tensor(axis, dtype=torch.float64), torch.tensor(angle, dtype=torch.float64))
    return torch.cat([torch.tensor(pos, dtype=torch.float64), q])


@settings(max_examples=40, deadline=None)
@given(
    frames=st.lists(st.integers(0, T - 1), min_size=3, max_size=3),
    near=st.lists(st.booleans(), min_size=3, max_size=3),
    obj_pos=vec3, obj_axis=vec3, obj_angle=st.floats(-3.1, 3.1),
    g_pos=vec3, g_axis=vec3, g_angle=st.floats(-3.1, 3.1),
)
def test_rigid_transform_invariance(frames, near, obj_pos, obj_axis, obj_angle, g_pos, g_axis, g_angle):
    ref_tips = torch.tensor(REF.fingertip_rel_obj)
    # tips near (dist 0.01) or clearly off (dist 0.1) their frame: no sample sits on the eps boundary
    rel = torch.stack([ref_tips[k] + torch.tensor([0.0, 0.002 if n else 0.02, 0.0] + [0.0] * 4) for k, n in zip(frames, near)])
    obj = _pose(obj_pos, obj_axis, obj_angle).expand(3, 7)
    g = _pose(g_pos, g_axis, g_angle)
    tips_world = pose_compose_torch(obj.unsqueeze(1), rel)  # [3,5,7]
    obj2 = pose_compose_torch(g.expand(3, 7), obj)
    tips_world2 = pose_compose_torch(g.expand(3, 5, 7), tips_world)

    outs = []
    for o, tw in ((obj, tips_world), (obj2, tips_world2)):
        r = GraspReward(RewardConfig(), REF, 3, "cpu", 80, dtype=torch.float64)
        rel_o = pose_relative_torch(o.unsqueeze(1).expand(3, 5, 7), tw)
        info = {
            "tip_rel_obj": rel_o, "contacts": torch.zeros(3, 5, dtype=torch.bool), "obj_lift": torch.zeros(3),
            "elapsed_steps": torch.ones(3, dtype=torch.long),
        }
        outs.append(r.compute(info))
    (t1, m1), (t2, m2) = outs
    assert torch.allclose(t1, t2, atol=1e-8)
    assert torch.equal(m1["k_max"], m2["k_max"])
    assert torch.equal(m1["k_max"] >= 0, torch.tensor(near))
