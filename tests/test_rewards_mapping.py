"""ViViDex trajectory-mapping baseline on known errors."""

import math

import numpy as np
import pytest
import torch

from adadex.geometry import pose_compose_torch, quat_from_axis_angle_torch
from adadex.retarget.reference import RobotReference
from adadex.rewards import TERM_KEYS, RewardConfig, build_reward
from adadex.rewards.trajectory_mapping import progress_frame

T, H, PRE = 5, 8, 2
Z = torch.tensor([0.0, 0.0, 1.0], dtype=torch.float64)


def make_reference() -> RobotReference:
    """Object still for frames 0..2, then lifted 0.05 m per frame; palm and tips ride with it."""
    tips = np.zeros((T, 5, 7))
    obj = np.zeros((T, 7))
    hand = np.zeros((T, 7))
    for k in range(T):
        for i in range(5):
            tips[k, i] = (0.1 * k, 0.02 * i, 0.05, 1, 0, 0, 0)
        obj[k] = (0.0, 0.0, 0.1 + 0.05 * max(0, k - PRE), 1, 0, 0, 0)
        hand[k] = (-0.2 + 0.01 * k, 0.0, obj[k, 2] + 0.1, 1, 0, 0, 0)
    return RobotReference(
        name="map", object_id="map", qpos=np.zeros((T, 17)), fingertip_rel_obj=tips, hand_base_pose=hand,
        object_pose=obj, pregrasp_index=PRE, fingertip_err=np.zeros(T), ik_err_pos=np.zeros(T),
        ik_err_rot=np.zeros(T), fps=30.0,
    )


REF = make_reference()


def ref_palm_rel(k: int) -> torch.Tensor:
    h, o = REF.hand_base_pose[k], REF.object_pose[k]
    return torch.tensor([h[0] - o[0], h[1] - o[1], h[2] - o[2], 1, 0, 0, 0], dtype=torch.float64)


def test_progress_frame():
    t = torch.tensor([0, 1, 2, 3, 7, 8, 20])
    # t / 8 * 4 = 0, .5, 1, 1.5, 3.5, 4, 10 -> halves round up, clamp to T-1
    assert progress_frame(t, H, T).tolist() == [0, 1, 1, 2, 4, 4, 4]


def _info(t, palm, tips, contacts, obj_init, obj, lift):
    return {
        "elapsed_steps": torch.tensor([t]),
        "palm_rel_obj": palm.unsqueeze(0).float(),
        "tip_rel_obj": tips.unsqueeze(0).float(),
        "contacts": torch.tensor([contacts], dtype=torch.bool),
        "obj_init_pose": obj_init.unsqueeze(0).float(),
        "obj_pose": obj.unsqueeze(0).float(),
        "obj_lift": torch.tensor([lift]),
    }


def test_pregrasp_stage_terms():
    r = build_reward(RewardConfig(kind="mapping", map_contact_groups="fingers"), REF, 1, "cpu", H)
    k = 1  # t = 2
    palm = ref_palm_rel(k).clone()
    palm[0] += 0.01
    palm[3:] = quat_from_axis_angle_torch(Z, torch.tensor(math.pi / 2, dtype=torch.float64))  # +0.1 * 0.5
    tips = torch.tensor(REF.fingertip_rel_obj[k]).clone()
    tips[:, 2] += 0.02
    init = torch.tensor([0.0, 0.0, 0.1, 1, 0, 0, 0], dtype=torch.float64)
    total, terms = r.compute(_info(2, palm, tips, [1, 1, 0, 0, 0], init, init, 0.3))
    e_hand = 0.01 + 0.05 + 0.02
    assert terms["map_hand"].item() == pytest.approx(10 * math.exp(-10 * e_hand), rel=1e-5)
    assert terms["map_contact"].item() == pytest.approx(1.0)  # 0.5 x 2 fingers
    assert terms["map_obj"].item() == 0.0 and terms["map_lift"].item() == 0.0  # pre-grasp: no object terms
    assert terms["map_stage"].item() == 0.0 and terms["map_frame"].item() == 1.0
    assert total.item() == pytest.approx(10 * math.exp(-10 * e_hand) + 1.0, rel=1e-5)
    assert set(TERM_KEYS) <= set(terms)


def test_manipulation_stage_terms():
    r = build_reward(RewardConfig(kind="mapping", map_contact_groups="fingers"), REF, 1, "cpu", H)
    k = 4  # t = 8; reference object moved +0.10 m in z since frame 0
    palm, tips = ref_palm_rel(k), torch.tensor(REF.fingertip_rel_obj[k])
    init = torch.cat([torch.tensor([0.3, 0.1, 0.05], dtype=torch.float64), quat_from_axis_angle_torch(Z, torch.tensor(1.0, dtype=torch.float64))])
    # object moved 0.09 m up (0.01 short) and turned 0.2 rad about its own x axis
    delta = torch.cat([torch.tensor([0.0, 0.0, 0.09], dtype=torch.float64),
                       quat_from_axis_angle_torch(torch.tensor([1.0, 0, 0], dtype=torch.float64), torch.tensor(0.2, dtype=torch.float64))])
    obj = pose_compose_torch(init, delta)
    total, terms = r.compute(_info(8, palm, tips, [1, 1, 1, 1, 1], init, obj, 0.09))
    r_obj = 10 * math.exp(-50 * (0.01 + 0.1 * 0.2 / math.pi))
    assert terms["map_hand"].item() == pytest.approx(10.0, rel=1e-5)
    assert terms["map_contact"].item() == pytest.approx(2.5)
    assert terms["map_obj"].item() == pytest.approx(r_obj, rel=1e-4)
    assert terms["map_lift"].item() == pytest.approx(2.5)
    assert total.item() == pytest.approx(10 + 2.5 + r_obj + 2.5, rel=1e-5)
    assert torch.allclose(total, terms["traj"] + terms["contact"] + terms["height"])
    # below the lift threshold, no bonus; with the contact-gated variant and no contact, no object term
    _, terms = r.compute(_info(8, palm, tips, [1, 1, 1, 1, 1], init, obj, 0.04))
    assert terms["map_lift"].item() == 0.0
    r2 = build_reward(RewardConfig(kind="mapping", map_obj_needs_contact=True, map_contact_groups="thumb_other"), REF, 1, "cpu", H)
    _, terms = r2.compute(_info(8, palm, tips, [0, 0, 0, 0, 0], init, obj, 0.09))
    assert terms["map_obj"].item() == 0.0 and terms["map_contact"].item() == 0.0
    _, terms = r2.compute(_info(8, palm, tips, [1, 1, 1, 0, 0], init, obj, 0.09))
    assert terms["map_contact"].item() == pytest.approx(1.0)  # thumb group + other-fingers group
    assert terms["map_obj"].item() == pytest.approx(r_obj, rel=1e-4)


def test_default_contact_term_is_the_papers_gate():
    """The paper's ViViDex contact term "follows Sec. III-B": contact_reward when the thumb and >= 2 other
    fingers touch, nothing for fewer (ViViDex's own per-finger term is map_contact_groups="fingers")."""
    cfg = RewardConfig(kind="mapping")
    assert cfg.map_contact_groups == "gate"
    r = build_reward(cfg, REF, 1, "cpu", H)
    palm, tips = ref_palm_rel(1), torch.tensor(REF.fingertip_rel_obj[1])
    init = torch.tensor([0.0, 0.0, 0.1, 1, 0, 0, 0], dtype=torch.float64)
    for touching, want in (([1, 1, 1, 0, 0], cfg.contact_reward), ([1, 1, 0, 0, 0], 0.0), ([0, 1, 1, 1, 1], 0.0)):
        _, terms = r.compute(_info(2, palm, tips, touching, init, init, 0.0))
        assert terms["map_contact"].item() == pytest.approx(want), touching
