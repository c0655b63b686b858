"""`xarm7_ability_fixed`: the xArm7 + Ability hand agent, repaired (DESIGN.md section 3).

What is wrong with mani-skill 3.0.1's shipped `xarm7_ability` and what this agent does instead
(measurements in docs/envs.md):

* SAPIEN's URDF loader turns every `<mimic>` tag into a PhysX *fixed tendon* (stiffness 1e5) that
  couples `<finger>_q2` to `<finger>_q1` (q2 = 1.0585 q1 + 0.7235). The shipped controller *also*
  drives the four `_q2` joints and its rest keyframe puts q2 = 0, which violates the tendon: the two
  fight and the state goes NaN within a few steps. Here only the 13 actuated joints
  (adadex.robot.ACTUATED_JOINTS) get drives; the `_q2` mimic joints are left to the tendons.
* Past q1 ~ 1.75 rad the tendon asks q2 beyond its own URDF limit (2.6586 at q1 = 1.83) and the
  state blows up. The finger flexors' joint limit *and* the controller's target are capped at
  adadex.robot.FINGER_Q1_CAP (1.7 rad).
* The shipped friction entry is misspelt (`thumnb_L2`): the thumb got no finger material.
* Self-collisions between hand links are disabled (collision group 2, bit 29): the real hand
  cannot self-penetrate and the simulation is several times faster.
* Actions are per-step joint-position deltas added to the previous *target* (use_target), clipped
  per joint to +/- ARM_DELTA / HAND_DELTA rad, and the resulting targets are clamped to the joint
  range so small actions accumulate without winding the target past a limit.
"""

from __future__ import annotations

from copy import deepcopy
from dataclasses import dataclass

import numpy as np
import sapien
import torch
from gymnasium import spaces
from mani_skill import PACKAGE_ASSET_DIR
from mani_skill.agents.base_agent import BaseAgent, Keyframe
from mani_skill.agents.controllers.pd_joint_pos import PDJointPosController, PDJointPosControllerConfig
from mani_skill.agents.registration import REGISTERED_AGENTS, register_agent
from mani_skill.utils import sapien_utils

from adadex.robot import (
    ACTUATED_JOINTS,
    ARM_JOINTS,
    FINGER_CONTACT_LINKS,
    FINGER_Q1_CAP,
    FINGERS,
    FINGERTIP_LINKS,
    HAND_ACTUATED,
    HAND_BASE_LINK,
    MIMIC_JOINTS,
    REFERENCE_JOINTS,
    expand_hand,
)

AGENT_UID = "xarm7_ability_fixed"

# ---- project choices (docs/envs.md) ------------------------------------------------------------
ARM_DELTA = 0.05  # rad per control step (20 Hz -> at most 1 rad/s per arm joint)
HAND_DELTA = 0.10  # rad per control step (2 rad/s per hand joint)
ARM_STIFFNESS, ARM_DAMPING, ARM_FORCE_LIMIT = 1e3, 1e2, 500.0  # as shipped


def pd_lead_steps(control_freq: int) -> int:
    """Control steps by which a PD joint drive (zero velocity target) lags a ramp: damping / stiffness
    seconds. An open-loop replay commands the reference this many steps ahead to cancel that lag."""
    return int(round(ARM_DAMPING / ARM_STIFFNESS * control_freq))
HAND_STIFFNESS, HAND_DAMPING = 1e3, 1e2  # as shipped
HAND_FORCE_LIMIT = 6.0  # N m: the URDF effort of the finger joints (shipped controller: 50 -> NaN, docs/envs.md)
FINGER_FRICTION = dict(static_friction=2.0, dynamic_friction=1.5, restitution=0.0)  # as shipped
# Stability (docs/envs.md "NaN under learned policies"): set on every actuated hand joint / every joint.
HAND_JOINT_ARMATURE = 1e-3  # kg m^2 reflected rotor inertia on the hand joints (PhysX default 0; measured, docs/envs.md)
MAX_JOINT_VELOCITY = 100.0  # rad/s PhysX joint velocity clamp (PhysX default 100)
HAND_MAX_DEPENETRATION_VELOCITY = None  # m/s on hand links (PhysX default 1e32, unlimited)
HAND_SELF_COLLISION_BIT = 29  # collision group 2 bit shared by all hand links -> no hand-hand contacts
# Arm rest configuration of the shipped keyframe; the hand open (q1 = 0, mimic q2 = 0.7235).
REST_ARM = np.array([0.0, -0.4, 0.0, 0.5, 0.0, 0.9, -3.0])


class ClampedDeltaJointPosController(PDJointPosController):
    config: ClampedDeltaJointPosControllerConfig

    def _initialize_action_space(self) -> None:
        low = np.broadcast_to(np.asarray(self.config.lower, dtype=np.float32), (len(self.joints),))
        high = np.broadcast_to(np.asarray(self.config.upper, dtype=np.float32), (len(self.joints),))
        self.single_action_space = spaces.Box(low.copy(), high.copy(), dtype=np.float32)
        self._act_lo = torch.as_tensor(low.copy(), device=self.device)
        self._act_hi = torch.as_tensor(high.copy(), device=self.device)
        self._tgt_lo = torch.as_tensor(np.asarray(self.config.target_lower, dtype=np.float32), device=self.device)
        self._tgt_hi = torch.as_tensor(np.asarray(self.config.target_upper, dtype=np.float32), device=self.device)

    def reset(self) -> None:
        # ManiSkill 3.0.1 restores scene._reset_mask to all-True before resetting controllers, so a
        # partial reset would overwrite every sub-env's accumulated target; the env stores the reset
        # indices on the scene (adadex_reset_idx) and only those targets are re-initialised here.
        idx = getattr(self.scene, "adadex_reset_idx", None)
        self._step = 0
        if idx is None or self._target_qpos is None:
            self._start_qpos = self.qpos.clone()
            self._target_qpos = self.qpos.clone()
        else:
            q = self.qpos
            self._start_qpos = q.clone()
            self._target_qpos = self._target_qpos.clone()
            self._target_qpos[idx] = q[idx]

    def set_action(self, action) -> None:
        action = self._preprocess_action(action)
        action = torch.as_tensor(action, dtype=torch.float32, device=self.device)
        action = torch.clamp(torch.nan_to_num(action, nan=0.0), self._act_lo, self._act_hi)
        self._step = 0
        self._start_qpos = self.qpos
        self._target_qpos = torch.clamp(self._target_qpos + action, self._tgt_lo, self._tgt_hi)
        self.set_drive_targets(self._target_qpos)

    def set_absolute_target(self, target: torch.Tensor, env_idx: torch.Tensor | None = None) -> None:
        """Set the (clamped) accumulated target directly, e.g. at reset or for open-loop replay."""
        target = torch.clamp(torch.as_tensor(target, dtype=torch.float32, device=self.device), self._tgt_lo, self._tgt_hi)
        if env_idx is None:
            self._target_qpos = target.expand_as(self._target_qpos).clone()
        else:
            self._target_qpos = self._target_qpos.clone()
            self._target_qpos[env_idx] = target
        self.set_drive_targets(self._target_qpos)


@dataclass
class ClampedDeltaJointPosControllerConfig(PDJointPosControllerConfig):
    """Delta joint-position control with per-joint action clipping and target clamping.

    `lower`/`upper` are the per-step delta bounds (the action space); `target_lower`/`target_upper`
    the range the accumulated target is clamped to.
    """

    target_lower: tuple[float, ...] = ()
    target_upper: tuple[float, ...] = ()

    controller_cls = ClampedDeltaJointPosController



def actuated_limits() -> tuple[np.ndarray, np.ndarray]:
    """Target range per actuated joint (ACTUATED_JOINTS order), finger flexors capped."""
    import xml.etree.ElementTree as ET

    from adadex.robot import urdf_path

    root = ET.parse(urdf_path()).getroot()
    lim = {}
    for j in root.iter("joint"):
        el = j.find("limit")
        if el is not None and j.get("type") == "revolute":
            lim[j.get("name")] = (float(el.get("lower")), float(el.get("upper")))
    lo = np.array([lim[n][0] for n in ACTUATED_JOINTS])
    hi = np.array([lim[n][1] for n in ACTUATED_JOINTS])
    for f in FINGERS[1:]:
        hi[ACTUATED_JOINTS.index(f"{f}_q1")] = min(hi[ACTUATED_JOINTS.index(f"{f}_q1")], FINGER_Q1_CAP)
    return lo, hi


def rest_qpos17() -> np.ndarray:
    """Mimic-consistent rest configuration, REFERENCE_JOINTS order."""
    return np.concatenate([REST_ARM, expand_hand(np.zeros(6))])


def _link_cfg() -> dict:
    return {name: dict(material="front_finger", patch_radius=0.05, min_patch_radius=0.04) for name in FINGER_CONTACT_LINKS}


class XArm7AbilityFixed(BaseAgent):
    uid = AGENT_UID
    urdf_path = f"{PACKAGE_ASSET_DIR}/robots/xarm7/xarm7_ability_right_hand.urdf"
    urdf_config = dict(_materials=dict(front_finger=FINGER_FRICTION), link=_link_cfg())
    # BaseAgent's keyframe qpos is in SAPIEN's active-joint order; _after_loading_articulation
    # re-maps this by name (see rest_qpos_sapien). Placeholder filled at class creation below.
    keyframes = dict(rest=Keyframe(qpos=np.zeros(17), pose=sapien.Pose(p=[-0.55, 0.0, 0.0])))

    def __init__(self, *args, **kwargs):
        self.ee_link_name = HAND_BASE_LINK
        super().__init__(*args, **kwargs)

    @property
    def _controller_configs(self):
        lo, hi = actuated_limits()
        n_arm = len(ARM_JOINTS)
        arm = ClampedDeltaJointPosControllerConfig(
            list(ARM_JOINTS), -ARM_DELTA, ARM_DELTA, ARM_STIFFNESS, ARM_DAMPING, ARM_FORCE_LIMIT,
            use_delta=True, use_target=True, normalize_action=False,
            target_lower=tuple(lo[:n_arm]), target_upper=tuple(hi[:n_arm]),
        )
        hand = ClampedDeltaJointPosControllerConfig(
            list(HAND_ACTUATED), -HAND_DELTA, HAND_DELTA, HAND_STIFFNESS, HAND_DAMPING, HAND_FORCE_LIMIT,
            use_delta=True, use_target=True, normalize_action=False,
            target_lower=tuple(lo[n_arm:]), target_upper=tuple(hi[n_arm:]),
        )
        return deepcopy(dict(pd_joint_delta_pos=dict(arm=arm, hand=hand)))

    def _after_loading_articulation(self) -> None:
        # Finger flexor joint limits capped (the tendon overshoots q2's limit past ~1.75 rad).
        for f in FINGERS[1:]:
            joint = self.robot.joints_map[f"{f}_q1"]
            for j in joint._objs:
                lim = np.array(j.limit, dtype=np.float64).reshape(1, 2)
                lim[0, 1] = min(lim[0, 1], FINGER_Q1_CAP)
                j.limit = lim
        hand_joints = set(HAND_ACTUATED) | set(MIMIC_JOINTS)
        for joint in self.robot.active_joints:
            for j in joint._objs:
                if HAND_JOINT_ARMATURE and joint.name in hand_joints:
                    j.set_armature(np.array([HAND_JOINT_ARMATURE]))
                j.set_max_velocity(MAX_JOINT_VELOCITY)
        if HAND_MAX_DEPENETRATION_VELOCITY is not None:
            for name in self.hand_link_names():
                for b in self.robot.links_map[name]._bodies:
                    b.max_depenetration_velocity = HAND_MAX_DEPENETRATION_VELOCITY
        # No contacts between hand links (nor between the hand and the wrist links 6/7 it is mounted
        # on): one shared group-2 bit on all of them.
        for name in self.hand_link_names() + ["link6", "link7"]:
            self.robot.links_map[name].set_collision_group_bit(group=2, bit_idx=HAND_SELF_COLLISION_BIT, bit=1)

    @staticmethod
    def hand_link_names() -> list[str]:
        """The hand base and every link below it (URDF structure of the Ability hand)."""
        return [HAND_BASE_LINK, "thumb_base"] + [f"{f}_{part}" for f in FINGERS for part in ("L1", "L2", "tip")]

    def _after_init(self) -> None:
        links = self.robot.get_links()
        self.tip_links = [sapien_utils.get_obj_by_name(links, n) for n in FINGERTIP_LINKS]
        self.finger_links = {
            f: [sapien_utils.get_obj_by_name(links, f"{f}_L1"), sapien_utils.get_obj_by_name(links, f"{f}_L2")]
            for f in FINGERS
        }
        self.hand_base = sapien_utils.get_obj_by_name(links, HAND_BASE_LINK)
        self.tcp = self.hand_base
        names = [j.name for j in self.robot.get_active_joints()]
        # index maps between SAPIEN's active-joint order and the project's named orders
        self.reference_to_sapien = torch.tensor([REFERENCE_JOINTS.index(n) for n in names], device=self.device)
        self.actuated_in_sapien = torch.tensor([names.index(n) for n in ACTUATED_JOINTS], device=self.device)
        self.sapien_joint_names = tuple(names)
        self.keyframes = dict(self.keyframes)
        self.keyframes["rest"] = Keyframe(
            qpos=rest_qpos17()[self.reference_to_sapien.cpu().numpy()], pose=sapien.Pose(p=[-0.55, 0.0, 0.0])
        )

    # ---- lean control path (docs/performance.md) -------------------------------------------------
    # `fast` is set by the env (AdaDexGraspEnv(fast=True), the default). It replaces ManiSkill's
    # CombinedController -> 2 x PDJointPosController -> 13 x ArticulationJoint.set_drive_target chain
    # (a to_tensor per joint) by one clamp over all 13 joints and one drive-target write. The targets
    # are the same float32 numbers, so the simulation is unchanged (tests/test_envs_fastpath.py).
    fast: bool = False

    def setup_fast_control(self) -> None:
        """Cache the 13-joint bounds and the PhysX joints; call after the controllers exist."""
        c = self.controller.controllers
        arm, hand = c["arm"], c["hand"]
        assert not arm.config.interpolate and not hand.config.interpolate  # before_simulation_step is a no-op
        self._n_arm = len(arm.joints)
        self._act_lo13 = torch.cat([arm._act_lo, hand._act_lo])
        self._act_hi13 = torch.cat([arm._act_hi, hand._act_hi])
        self._tgt_lo13 = torch.cat([arm._tgt_lo, hand._tgt_lo])
        self._tgt_hi13 = torch.cat([arm._tgt_hi, hand._tgt_hi])
        self._joints13 = list(arm.joints) + list(hand.joints)
        self._px_joints13 = None if self.scene.gpu_sim_enabled else [j._objs[0] for j in self._joints13]
        if self._px_joints13 is not None and self.device.type != "cpu":
            self._px_joints13 = None  # CPU physics with tensors elsewhere: the torch path
        self._np_act_lo, self._np_act_hi, self._np_tgt_lo, self._np_tgt_hi = (
            x.cpu().numpy() for x in (self._act_lo13, self._act_hi13, self._tgt_lo13, self._tgt_hi13)
        )
        self._np13 = None  # (target [1,13] numpy, arm view, hand view) of the last fast set_action

    def set_action(self, action) -> None:
        if not self.fast:
            return super().set_action(action)
        c = self.controller.controllers
        arm, hand = c["arm"], c["hand"]
        n = self.scene.num_envs
        if self._px_joints13 is not None:  # CPU, one sub-env: numpy (a fraction of torch's per-op cost)
            if isinstance(action, torch.Tensor):
                a = action.numpy() if action.device.type == "cpu" and not action.requires_grad else action.detach().cpu().numpy()
            else:
                a = np.asarray(action)
            a = a.astype(np.float32, copy=False)
            assert a.shape == (1, 13), (a.shape, (1, 13))
            if np.isnan(a).any():  # same rule as BaseAgent.set_action on CPU
                raise ValueError("Action cannot be NaN. Environment received:", action)
            prev = self._np13
            if prev is None or arm._target_qpos is not prev[1] or hand._target_qpos is not prev[2]:
                prev = (np.concatenate([arm._target_qpos.numpy(), hand._target_qpos.numpy()], -1),)
            a = np.minimum(np.maximum(a, self._np_act_lo), self._np_act_hi)
            target = np.minimum(np.maximum(prev[0] + a, self._np_tgt_lo), self._np_tgt_hi)
            t = torch.from_numpy(target)
            arm._target_qpos, hand._target_qpos = t[:, : self._n_arm], t[:, self._n_arm :]
            self._np13 = (target, arm._target_qpos, hand._target_qpos)
            arm._step = hand._step = 0
            for joint, value in zip(self._px_joints13, target[0].tolist()):
                joint.set_drive_target(value)
            return
        if not isinstance(action, torch.Tensor) or action.dtype != torch.float32 or action.device != self.device:
            action = torch.as_tensor(action, dtype=torch.float32, device=self.device)
        assert action.shape == (n, 13), (action.shape, (n, 13))
        action = torch.clamp(torch.nan_to_num(action, nan=0.0), self._act_lo13, self._act_hi13)
        target = torch.clamp(torch.cat([arm._target_qpos, hand._target_qpos], -1) + action, self._tgt_lo13, self._tgt_hi13)
        arm._target_qpos, hand._target_qpos = target[:, : self._n_arm], target[:, self._n_arm :]
        arm._step = hand._step = 0
        self.write_drive_targets(target)

    def write_drive_targets(self, target13: torch.Tensor) -> None:
        """All 13 PD targets in one pass (CPU: PhysX joints directly; GPU: one indexed write)."""
        if self._px_joints13 is None:
            self.robot.set_joint_drive_targets(target13, self._joints13)
        else:
            for joint, value in zip(self._px_joints13, target13[0].tolist()):
                joint.set_drive_target(value)

    def before_simulation_step(self) -> None:
        if not self.fast:  # the fast controllers do not interpolate: nothing to do per sub-step
            super().before_simulation_step()

    def qpos17_to_sapien(self, qpos17: torch.Tensor) -> torch.Tensor:
        """[..., 17] REFERENCE_JOINTS order -> [..., 17] SAPIEN active-joint order."""
        return qpos17[..., self.reference_to_sapien]

    def numpy_targets(self) -> tuple[np.ndarray, tuple[torch.Tensor, torch.Tensor]]:
        """([1, 13] float32 numpy copy-free view of the current targets where possible, (arm, hand)
        target tensors it was read from) for the CPU fast path (one sub-env, CPU tensors)."""
        c = self.controller.controllers
        arm_t, hand_t = c["arm"]._target_qpos, c["hand"]._target_qpos
        prev = self._np13
        if prev is not None and arm_t is prev[1] and hand_t is prev[2]:
            return prev[0], (arm_t, hand_t)
        return np.concatenate([arm_t.numpy(), hand_t.numpy()], -1), (arm_t, hand_t)

    def actuated_targets(self) -> torch.Tensor:
        """[B, 13] current accumulated drive targets (ACTUATED_JOINTS order)."""
        c = self.controller.controllers
        return torch.cat([c["arm"]._target_qpos, c["hand"]._target_qpos], dim=-1)

    def set_actuated_targets(self, target13: torch.Tensor, env_idx: torch.Tensor | None = None) -> None:
        c = self.controller.controllers
        c["arm"].set_absolute_target(target13[..., : len(ARM_JOINTS)], env_idx)
        c["hand"].set_absolute_target(target13[..., len(ARM_JOINTS) :], env_idx)


if AGENT_UID not in REGISTERED_AGENTS:
    register_agent()(XArm7AbilityFixed)

__all__ = ["XArm7AbilityFixed", "AGENT_UID", "ARM_DELTA", "HAND_DELTA", "MIMIC_JOINTS", "actuated_limits", "rest_qpos17"]
