"""Trajectory-following reward, contact gate, height term and ablations on a hand-made 5-frame reference."""

import math

import numpy as np
import pytest
import torch

from adadex.geometry import quat_angle_torch, quat_from_axis_angle_torch
from adadex.retarget.reference import RobotReference
from adadex.rewards import TERM_KEYS, RewardConfig, build_reward
from adadex.rewards.contact import grasp_gate
from adadex.rewards.height import height_reward
from adadex.rewards.trajectory_following import TrajectoryFollowing

T = 5
STEP = 0.1  # each tip moves 0.1 m in x per frame: neighbouring frames are dist 0.5 apart (>> eps)
ID_Q = np.array([1.0, 0.0, 0.0, 0.0])


def ref_tips() -> np.ndarray:
    tips = np.zeros((T, 5, 7))
    for k in range(T):
        for i in range(5):
            tips[k, i, :3] = (k * STEP, 0.02 * i, 0.05)
            tips[k, i, 3:] = ID_Q
    return tips


def make_reference(tips: np.ndarray | None = None, pregrasp: int = 2) -> RobotReference:
    tips = ref_tips() if tips is None else tips
    n = tips.shape[0]
    obj = np.tile(np.r_[0.0, 0.0, 0.1, ID_Q], (n, 1))
    hand = np.tile(np.r_[-0.2, 0.0, 0.2, ID_Q], (n, 1))
    return RobotReference(
        name="test", object_id="test", qpos=np.zeros((n, 17)), fingertip_rel_obj=tips, hand_base_pose=hand,
        object_pose=obj, pregrasp_index=pregrasp, fingertip_err=np.zeros(n), ik_err_pos=np.zeros(n),
        ik_err_rot=np.zeros(n), fps=30.0,
    )


def state(k: int, dy: float = 0.0, yaw: float = 0.0) -> torch.Tensor:
    """Fingertips at reference frame k, each shifted dy in y and rotated yaw about z: dist = 5 (dy + 0.03 yaw)."""
    s = torch.tensor(ref_tips()[k], dtype=torch.float32)
    s[:, 1] += dy
    s[:, 3:] = quat_from_axis_angle_torch(torch.tensor([0.0, 0.0, 1.0]), torch.tensor(yaw)).expand(5, 4)
    return s


def far() -> torch.Tensor:
    return state(0, dy=0.5)


def info_for(tips: torch.Tensor, contacts=None, lift=None) -> dict:
    b = tips.shape[0]
    return {
        "tip_rel_obj": tips,
        "contacts": torch.zeros(b, 5, dtype=torch.bool) if contacts is None else torch.as_tensor(contacts),
        "obj_lift": torch.zeros(b) if lift is None else torch.as_tensor(lift, dtype=torch.float32),
        "success": torch.zeros(b, dtype=torch.bool),
        "elapsed_steps": torch.ones(b, dtype=torch.long),
        "palm_rel_obj": torch.tensor([[-0.2, 0, 0.1, 1, 0, 0, 0]]).expand(b, 7),
        "obj_pose": torch.tensor([[0, 0, 0.1, 1, 0, 0, 0]]).expand(b, 7),
        "obj_init_pose": torch.tensor([[0, 0, 0.1, 1, 0, 0, 0]]).expand(b, 7),
    }


def pay(d: float, k: int) -> float:
    return (1.0 - math.tanh(d)) * (30.0 + 0.2 * k)


def test_quat_angle_basics():
    q = quat_from_axis_angle_torch(torch.tensor([0.0, 0.0, 1.0]), torch.tensor(0.3))
    assert quat_angle_torch(q, torch.tensor([1.0, 0, 0, 0])).item() == pytest.approx(0.3, abs=1e-6)
    assert quat_angle_torch(q, -q).item() == pytest.approx(0.0, abs=1e-6)  # double cover


def test_trajectory_payments_sequence_and_partial_reset():
    r = build_reward(RewardConfig(), make_reference(), num_envs=2, device="cpu", horizon=80)
    # (env0 state, env1 state, expected env0 payment, expected env1 payment, env0 k_max, env1 k_max)
    script = [
        (state(1, dy=0.004), state(2, yaw=0.1), pay(0.02, 1), pay(0.015, 2), 1, 2),
        (state(1), state(2, dy=0.002), 0.0, 0.0, 1, 2),  # same k: no payment
        (state(0), far(), 0.0, 0.0, 0, -1),  # going back / no match: no payment
        (state(3, dy=0.006), state(4), pay(0.03, 3), pay(0.0, 4), 3, 4),
        (far(), state(4), 0.0, 0.0, -1, 4),
        (state(4, dy=-0.002, yaw=0.05), state(3), pay(0.01 + 0.0075, 4), 0.0, 4, 3),
    ]
    for s0, s1, p0, p1, k0, k1 in script:
        total, terms = r.compute(info_for(torch.stack([s0, s1])))
        assert terms["traj"].tolist() == pytest.approx([p0, p1], abs=1e-4)
        assert terms["k_max"].tolist() == [k0, k1]
        assert total.tolist() == pytest.approx([p0, p1], abs=1e-4)  # no contact, no lift
    assert terms["demo_progress"].tolist() == pytest.approx([1.0, 1.0])

    r.reset(torch.tensor([0]))  # env 0 starts a new episode, env 1 keeps best_k = 4
    assert r.compute(info_for(torch.stack([far(), far()])))[1]["demo_progress"].tolist() == [0.0, 1.0]
    _, terms = r.compute(info_for(torch.stack([state(1, dy=0.004), state(2)])))
    assert terms["traj"].tolist() == pytest.approx([pay(0.02, 1), 0.0], abs=1e-4)
    assert terms["demo_progress"].tolist() == pytest.approx([0.25, 1.0])
    r.reset(torch.tensor([False, True]))  # bool mask resets env 1 only
    _, terms = r.compute(info_for(torch.stack([state(1), state(2)])))
    assert terms["traj"].tolist() == pytest.approx([0.0, pay(0.0, 2)], abs=1e-4)


def test_k_max_takes_the_furthest_matching_frame():
    tips = ref_tips()
    tips[3] = tips[2]  # frames 2 and 3 identical -> k_max = 3
    f = TrajectoryFollowing(torch.tensor(tips, dtype=torch.float32), 1, 1.0, 0.03, 30.0, 0.2, 0.04)
    out = f.compute(state(2, dy=0.001).unsqueeze(0))
    assert out["k_max"].item() == 3
    assert out["reward"].item() == pytest.approx(pay(0.005, 3), abs=1e-4)


def test_eps_is_strict():
    f = TrajectoryFollowing(torch.tensor(ref_tips(), dtype=torch.float64), 1, 1.0, 0.03, 30.0, 0.2, 0.04)
    s = state(1).double()
    s[:, 1] += 0.0081  # dist 0.0405 >= eps
    assert f.compute(s.unsqueeze(0))["k_max"].item() == -1


def test_pregrasp_frames_only():
    r = build_reward(RewardConfig(traj_frames="pregrasp"), make_reference(pregrasp=2), 1, "cpu", 80)
    _, terms = r.compute(info_for(state(4).unsqueeze(0)))
    assert terms["k_max"].item() == -1 and terms["traj"].item() == 0.0
    _, terms = r.compute(info_for(state(2).unsqueeze(0)))
    assert terms["traj"].item() == pytest.approx(pay(0.0, 2), abs=1e-4)
    assert terms["demo_progress"].item() == pytest.approx(1.0)  # 2 / (3 - 1)


def test_contact_gate():
    c = torch.tensor(
        [
            [1, 1, 1, 0, 0],  # thumb + 2: yes
            [1, 1, 0, 0, 0],  # thumb + 1: no
            [0, 1, 1, 1, 0],  # 3 fingers, no thumb: no
            [1, 1, 1, 1, 1],  # all: yes
            [0, 0, 0, 0, 0],
        ],
        dtype=torch.bool,
    )
    assert grasp_gate(c).tolist() == [True, False, False, True, False]


def test_height_term():
    lift = torch.tensor([0.20, 0.19, 0.30, -0.05, 0.0])
    r_h = height_reward(lift, 50.0, 0.20, 20.0)
    assert r_h.tolist() == pytest.approx([10.0 + 20.0, 9.5, 30.0, 0.0, 0.0], abs=1e-5)
    assert height_reward(lift, 50.0, 0.20, 20.0, proportional=False).tolist() == pytest.approx([20, 0, 20, 0, 0])


GRASP = [1, 1, 1, 0, 0]
NO_GRASP = [1, 1, 0, 0, 0]


def _ablation_batch():
    tips = torch.stack([state(1), state(1), far(), far()])
    contacts = torch.tensor([GRASP, NO_GRASP, GRASP, NO_GRASP], dtype=torch.bool)
    lift = [0.20, 0.20, 0.10, 0.10]
    return info_for(tips, contacts, lift)


@pytest.mark.parametrize(
    "kw, expected",
    [
        # full: R_t + 2 * gate * (1 + R_h); R_h(0.2) = 10 + 20, R_h(0.1) = 5
        ({}, [pay(0, 1) + 2 * 31, pay(0, 1), 2 * 6, 0.0]),
        ({"use_traj": False}, [2 * 31, 0.0, 2 * 6, 0.0]),
        ({"use_contact": False}, [pay(0, 1) + 2 * 30, pay(0, 1) + 2 * 30, 2 * 5, 2 * 5]),
        ({"use_height": False}, [pay(0, 1) + 2 * 21, pay(0, 1), 2 * 1, 0.0]),
    ],
)
def test_ablations(kw, expected):
    r = build_reward(RewardConfig(**kw), make_reference(), 4, "cpu", 80)
    total, terms = r.compute(_ablation_batch())
    assert total.tolist() == pytest.approx(expected, abs=1e-4)
    assert set(TERM_KEYS) <= set(terms)
    assert torch.allclose(total, terms["traj"] + terms["contact"] + terms["height"])
    assert terms["k_max"].tolist() == [1, 1, -1, -1]  # diagnostics kept even without the traj term


def test_config_from_mapping_and_validation():
    r = build_reward({"use_traj": False, "contact_reward": 1.0}, make_reference(), 1, "cpu", 80)
    assert r.cfg.use_traj is False and r.cfg.contact_reward == 1.0
    with pytest.raises(ValueError):
        RewardConfig(kind="nope")
    with pytest.raises(ValueError):
        RewardConfig(traj_frames="some")


@pytest.mark.gpu
@pytest.mark.skipif(not torch.cuda.is_available(), reason="needs CUDA")
def test_cuda_matches_cpu():
    outs = []
    for dev in ("cpu", "cuda"):
        r = build_reward(RewardConfig(), make_reference(), 4, dev, 80)
        info = {k: v.to(dev) for k, v in _ablation_batch().items()}
        total, terms = r.compute(info)
        assert total.device.type == dev
        outs.append(total.cpu())
    assert torch.allclose(outs[0], outs[1], atol=1e-5)


def test_skipping_unmatchable_steps_changes_no_output():
    """`TrajectoryFollowing` skips the rotation part when no frame's position part is under eps; every output
    of every step equals the full computation's, bit for bit, on a run of near and far states (batch 1, 3)."""
    from adadex.retarget import load_reference

    ref = torch.as_tensor(np.asarray(load_reference("mustard_pose1").fingertip_rel_obj), dtype=torch.float32)
    c = RewardConfig()
    gen = torch.Generator().manual_seed(0)
    for b in (1, 3):
        fast = TrajectoryFollowing(ref, b, c.a1, c.a2, c.eta, c.b, c.eps)
        full = TrajectoryFollowing(ref, b, c.a1, c.a2, c.eta, c.b, c.eps)
        full._no_frame_can_match = lambda tips: False
        skipped = paid = 0
        for step in range(300):
            if step % 60 == 0:
                fast.reset(), full.reset()
            k = min(ref.shape[0] - 1, step % 60 * 5)
            noise = (0.0005, 0.002, 0.01, 0.05)[int(torch.randint(0, 4, (1,), generator=gen))]
            tips = ref[k].expand(b, 5, 7) + noise * torch.randn(b, 5, 7, generator=gen)
            skipped += fast._no_frame_can_match(tips)
            out_fast, out_full = fast.compute(tips), full.compute(tips)
            assert out_fast.keys() == out_full.keys()
            for key in out_full:
                torch.testing.assert_close(out_fast[key], out_full[key], rtol=0, atol=0, equal_nan=True, msg=key)
            assert torch.equal(fast.best_k, full.best_k)
            paid += bool((out_full["reward"] > 0).any())
        assert 30 < skipped < 270 and paid > 5  # both paths ran, frames were matched and paid
