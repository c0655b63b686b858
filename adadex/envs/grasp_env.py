"""`AdaDexGrasp-v0`: reach, grasp and lift one YCB object with the xArm7 + Ability hand (state obs).

All physics-facing constants are project choices (docs/envs.md). Everything per step is batched
torch and runs unchanged on `physx_cpu` (num_envs = 1, ManiSkill's rule) and `physx_cuda`.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import sapien
import torch
from mani_skill.envs.sapien_env import BaseEnv
from mani_skill.sensors.camera import CameraConfig
from mani_skill.utils import sapien_utils
from mani_skill.utils.registration import register_env
from mani_skill.utils.scene_builder.table import TableSceneBuilder
from mani_skill.utils.structs.pose import Pose
from mani_skill.utils.structs.types import SceneConfig, SimConfig

from adadex.envs.agent import AGENT_UID, XArm7AbilityFixed, actuated_limits
from adadex.envs.objects import GraspObject
from adadex.robot import ACTUATED_JOINTS, FINGERS, REFERENCE_JOINTS, ROBOT_BASE_POSITION, expand_hand

ENV_ID = "AdaDexGrasp-v0"

# ---- project choices (docs/envs.md) ------------------------------------------------------------
SIM_FREQ = 100  # Hz; 5 PhysX steps per 20 Hz control step
SOLVER_POSITION_ITERATIONS = 20  # ManiSkill's note: ">= 20 preferred for stable grasps" (default 15)
SOLVER_VELOCITY_ITERATIONS = 1
CONTACT_FORCE_THRESHOLD = 0.1  # N: a finger "touches" when |F(finger link, object)| exceeds this
SUCCESS_LIFT = 0.20  # m (paper)
POS_NOISE_MAX = 0.05  # m, P_max (paper: U(-sigma 5 cm, +sigma 5 cm))
YAW_NOISE_MAX_DEG = 30.0  # deg, Theta_max (paper)
REST_CLEARANCE = 1e-4  # m above the table at reset (the object settles onto it, < 1 mm)
NAN_POLICIES = ("raise", "terminate")


def _quat_mul(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    aw, ax, ay, az = a.unbind(-1)
    bw, bx, by, bz = b.unbind(-1)
    return torch.stack(
        [
            aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
        ],
        -1,
    )


def _quat_conj(q: torch.Tensor) -> torch.Tensor:
    return torch.cat([q[..., :1], -q[..., 1:]], -1)


def _quat_apply(q: torch.Tensor, v: torch.Tensor) -> torch.Tensor:
    w, xyz = q[..., :1], q[..., 1:]
    t = 2.0 * torch.cross(xyz, v, dim=-1)
    return v + w * t + torch.cross(xyz, t, dim=-1)


def pose_in_frame(frame: torch.Tensor, pose: torch.Tensor) -> torch.Tensor:
    """frame [B,7], pose [B,7] or [B,K,7] (world, pos + wxyz) -> pose expressed in frame."""
    if pose.ndim == 3:
        frame = frame[:, None, :].expand_as(pose)
    qi = _quat_conj(frame[..., 3:])
    p = _quat_apply(qi, pose[..., :3] - frame[..., :3])
    return torch.cat([p, _quat_mul(qi, pose[..., 3:])], -1)


class NonFiniteStateError(RuntimeError):
    """The physics state went NaN/inf; the message names the sub-env(s) and the step."""


@register_env(ENV_ID, max_episode_steps=80)
class AdaDexGraspEnv(BaseEnv):
    SUPPORTED_ROBOTS = [AGENT_UID]
    SUPPORTED_REWARD_MODES = ("dense", "normalized_dense", "sparse", "none")
    agent: XArm7AbilityFixed

    def __init__(
        self,
        *args,
        task: str = "sugar_pose2",
        reference=None,
        reward_cfg=None,
        horizon: int = 80,
        control_freq: int = 20,
        pos_noise_max: float = POS_NOISE_MAX,
        yaw_noise_max_deg: float = YAW_NOISE_MAX_DEG,
        contact_force_threshold: float = CONTACT_FORCE_THRESHOLD,
        success_lift: float = SUCCESS_LIFT,
        nan_policy: str = "raise",
        use_ycb: bool | None = None,
        robot_uids: str = AGENT_UID,
        **kwargs,
    ):
        from adadex.envs.tasks import resolve_task

        if nan_policy not in NAN_POLICIES:
            raise ValueError(f"nan_policy must be one of {NAN_POLICIES}, got {nan_policy!r}")
        if SIM_FREQ % control_freq != 0:
            raise ValueError(f"control_freq {control_freq} must divide the sim frequency {SIM_FREQ} Hz")
        self.task = task
        self.object_name, self.reference = resolve_task(task, reference)
        self.reward_cfg = reward_cfg
        self.horizon = int(horizon)
        self._control_freq = int(control_freq)
        self.pos_noise_max = float(pos_noise_max)
        self.yaw_noise_max = math.radians(float(yaw_noise_max_deg))
        self.contact_force_threshold = float(contact_force_threshold)
        self.success_lift = float(success_lift)
        self.nan_policy = nan_policy
        self._use_ycb = use_ycb
        self.reward = None
        self._sigma_value: float | torch.Tensor = 0.0
        self._contact_query = None
        self._pose_cache = None
        super().__init__(*args, robot_uids=robot_uids, **kwargs)

    # ---- configuration ------------------------------------------------------------------------
    @property
    def _default_sim_config(self):
        return SimConfig(
            sim_freq=SIM_FREQ,
            control_freq=self._control_freq,
            scene_config=SceneConfig(
                solver_position_iterations=SOLVER_POSITION_ITERATIONS,
                solver_velocity_iterations=SOLVER_VELOCITY_ITERATIONS,
            ),
        )

    @property
    def _default_sensor_configs(self):
        return []

    @property
    def _default_human_render_camera_configs(self):
        pose = sapien_utils.look_at(eye=[0.45, 0.65, 0.55], target=[-0.15, 0.0, 0.12])
        return CameraConfig("render_camera", pose, 512, 512, 1.0, 0.01, 100)

    def _load_agent(self, options: dict):
        super()._load_agent(options, sapien.Pose(p=list(ROBOT_BASE_POSITION)))

    def _load_scene(self, options: dict):
        self.table_scene = TableSceneBuilder(self)
        self.table_scene.build()
        self.grasp_object = GraspObject(self.object_name, use_ycb=self._use_ycb)
        self.obj = self.grasp_object.build(self.scene, name="object")

    def _after_reconfigure(self, options: dict):
        dev = self.device
        n = self.num_envs
        ref = self.reference
        lo, hi = actuated_limits()
        # Robot start: reference frame 0, actuated values clamped into the target range, mimic re-derived.
        q17 = np.asarray(ref.qpos[0], dtype=np.float64)
        act = np.clip(q17[[REFERENCE_JOINTS.index(j) for j in ACTUATED_JOINTS]], lo, hi)
        q17 = np.concatenate([act[:7], expand_hand(act[7:])])
        self._init_qpos17 = torch.tensor(q17, dtype=torch.float32, device=dev)
        self._init_qpos = self.agent.qpos17_to_sapien(self._init_qpos17)
        self._ref_obj_pose0 = torch.tensor(ref.object_pose[0], dtype=torch.float32, device=dev)
        self.obj_init_pose = self._ref_obj_pose0.expand(n, 7).clone()
        self._sigma = torch.zeros(n, device=dev)
        self.set_pose_noise(self._sigma_value)
        self._sapien_to_reference = torch.tensor(
            [self.agent.sapien_joint_names.index(j) for j in REFERENCE_JOINTS], device=dev
        )
        self._finger_links = [self.agent.finger_links[f] for f in FINGERS]
        self._contact_query = None
        if self.reward_cfg is not None and self.reward is None:
            from adadex.rewards import build_reward  # lazy: envs work without the rewards package

            self.reward = build_reward(self.reward_cfg, self.reference, num_envs=n, device=dev, horizon=self.horizon)

    def reset(self, seed=None, options=None):
        try:
            return super().reset(seed=seed, options=options)
        finally:
            if getattr(self, "scene", None) is not None:
                self.scene.adadex_reset_idx = None

    # ---- curriculum noise ---------------------------------------------------------------------
    def set_pose_noise(self, sigma: float | torch.Tensor) -> None:
        """Noise factor in [0, 1] (float or [num_envs]); used at the next reset of each sub-env."""
        self._sigma_value = sigma
        if not hasattr(self, "_sigma"):
            return
        s = torch.as_tensor(sigma, dtype=torch.float32, device=self.device)
        if s.ndim == 0:
            s = s.expand(self.num_envs)
        if s.shape != (self.num_envs,):
            raise ValueError(f"set_pose_noise: sigma must be a float or shape [{self.num_envs}], got {list(s.shape)}")
        if not torch.all((s >= 0) & (s <= 1)):
            raise ValueError("set_pose_noise: sigma must lie in [0, 1]")
        self._sigma = s.clone()

    @property
    def pose_noise(self) -> torch.Tensor:
        return self._sigma

    # ---- episode ------------------------------------------------------------------------------
    def _initialize_episode(self, env_idx: torch.Tensor, options: dict):
        with torch.device(self.device):
            b = len(env_idx)
            self.agent.reset(self._init_qpos.expand(b, -1))
            self.scene.adadex_reset_idx = env_idx
            sigma = self._sigma[env_idx]
            u = torch.rand(b, 3) * 2 - 1
            xy = self._ref_obj_pose0[:2].expand(b, 2) + u[:, :2] * (sigma * self.pos_noise_max)[:, None]
            yaw = u[:, 2] * sigma * self.yaw_noise_max
            q_yaw = torch.stack([torch.cos(yaw / 2), torch.zeros(b), torch.zeros(b), torch.sin(yaw / 2)], -1)
            q = _quat_mul(q_yaw, self._ref_obj_pose0[3:].expand(b, 4))
            q = q / q.norm(dim=-1, keepdim=True)
            z = self.grasp_object.rest_z(q) + REST_CLEARANCE
            pose = torch.cat([xy, z[:, None], q], -1)
            self.obj.set_pose(Pose.create(pose))
            self.obj.set_linear_velocity(torch.zeros(b, 3))
            self.obj.set_angular_velocity(torch.zeros(b, 3))
            self.obj_init_pose[env_idx] = pose
            if self.reward is not None:
                self.reward.reset(env_idx)

    # ---- observations -------------------------------------------------------------------------
    def _get_obs_agent(self):
        qpos = self.agent.robot.get_qpos()[:, self._sapien_to_reference]
        qvel = self.agent.robot.get_qvel()[:, self._sapien_to_reference]
        return dict(qpos=qpos, qvel=qvel, target=self.agent.actuated_targets())

    def _world_poses(self) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """(tips [B,5,7], hand base [B,7], object [B,7]) world poses, read once per step."""
        if self._pose_cache is None:
            tips = torch.stack([lk.pose.raw_pose for lk in self.agent.tip_links], 1)
            self._pose_cache = (tips, self.agent.hand_base.pose.raw_pose, self.obj.pose.raw_pose)
        return self._pose_cache

    def _get_obs_extra(self, info: dict):
        base = self.agent.robot.pose.raw_pose  # the fixed arm base, [B,7]
        tips_w, hand_w, obj_w = self._world_poses()
        tips = pose_in_frame(base, tips_w)
        obj = pose_in_frame(base, obj_w)
        qi = _quat_conj(base[:, 3:])
        lin = _quat_apply(qi, self.obj.linear_velocity)
        ang = _quat_apply(qi, self.obj.angular_velocity)
        b = obj.shape[0]
        return dict(
            hand_pose=pose_in_frame(base, hand_w),
            tip_poses=tips.reshape(b, -1),
            obj_pose=obj,
            obj_vel=torch.cat([lin, ang], -1),
            tip_to_obj=(tips[..., :3] - obj[:, None, :3]).reshape(b, -1),
            contacts=info["contacts"].float(),
            obj_lift=info["obj_lift"][:, None],
            progress=(info["elapsed_steps"].float() / self.horizon).reshape(b, 1),
        )

    # ---- contacts -----------------------------------------------------------------------------
    def finger_contact_forces(self) -> torch.Tensor:
        """[B, 5] largest contact-force magnitude (N) between each finger's L1/L2 links and the object."""
        links = [lk for pair in self._finger_links for lk in pair]  # 10 links, finger-major
        n = self.num_envs
        if self.gpu_sim_enabled:
            px = self.scene.px
            if self._contact_query is None:
                pairs = [p for lk in links for p in zip(lk._bodies, self.obj._bodies)]
                self._contact_query = px.gpu_create_contact_pair_impulse_query(pairs)
            px.gpu_query_contact_pair_impulses(self._contact_query)
            imp = self._contact_query.cuda_impulses.torch().clone().reshape(len(links), n, 3)
        else:
            ent = {lk._bodies[0].entity: i for i, lk in enumerate(links)}
            obj_ent = self.obj._bodies[0].entity
            acc = np.zeros((len(links), 3))
            for c in self.scene.px.get_contacts():
                e0, e1 = c.bodies[0].entity, c.bodies[1].entity
                if e0 is obj_ent and e1 in ent:
                    i, sign = ent[e1], -1.0
                elif e1 is obj_ent and e0 in ent:
                    i, sign = ent[e0], 1.0
                else:
                    continue
                for pt in c.points:
                    acc[i] += sign * np.asarray(pt.impulse)
            imp = torch.as_tensor(acc, dtype=torch.float32, device=self.device).reshape(len(links), 1, 3)
        force = imp.norm(dim=-1) / self.scene.px.timestep  # [10, B]
        return force.reshape(5, 2, n).amax(dim=1).T

    # ---- evaluation / reward ------------------------------------------------------------------
    def _check_finite(self, obj_pose: torch.Tensor, qpos: torch.Tensor) -> torch.Tensor:
        bad = ~(torch.isfinite(obj_pose).all(-1) & torch.isfinite(qpos).all(-1))
        if self.nan_policy == "raise" and bool(bad.any()):
            idx = torch.nonzero(bad).flatten().tolist()
            step = self._elapsed_steps.reshape(-1)[idx[0]].item()
            raise NonFiniteStateError(
                f"{ENV_ID} task {self.task!r}: non-finite physics state in sub-env(s) {idx[:8]} at step {int(step)}"
            )
        return bad

    def evaluate(self) -> dict[str, Any]:
        self._pose_cache = None
        tips_w, hand_w, obj_pose = self._world_poses()
        qpos = self.agent.robot.get_qpos()
        bad = self._check_finite(obj_pose, qpos)
        tip_rel = pose_in_frame(obj_pose, tips_w)
        palm_rel = pose_in_frame(obj_pose, hand_w)
        lift = obj_pose[:, 2] - self.obj_init_pose[:, 2]
        contacts = self.finger_contact_forces() > self.contact_force_threshold
        info = dict(
            success=(lift >= self.success_lift) & ~bad,
            fail=bad,
            obj_lift=torch.nan_to_num(lift),
            contacts=contacts,
            tip_rel_obj=torch.nan_to_num(tip_rel),
            palm_rel_obj=torch.nan_to_num(palm_rel),
            obj_pose=obj_pose,
            obj_init_pose=self.obj_init_pose.clone(),
            elapsed_steps=self._elapsed_steps.clone(),
        )
        return info

    def compute_dense_reward(self, obs: Any, action: torch.Tensor, info: dict):
        if self.reward is None:
            return info["success"].float()
        total, terms = self.reward.compute(info)
        for key, value in terms.items():
            info[f"reward_terms/{key}"] = value
        if "demo_progress" in terms:
            info["demo_progress"] = terms["demo_progress"]
        return total

    def compute_normalized_dense_reward(self, obs: Any, action: torch.Tensor, info: dict):
        scale = getattr(self.reward, "max_reward", None) if self.reward is not None else None
        reward = self.compute_dense_reward(obs=obs, action=action, info=info)
        return reward / float(scale) if scale else reward

    # ---- open-loop helpers --------------------------------------------------------------------
    def set_actuated_targets(self, target13: torch.Tensor, env_idx: torch.Tensor | None = None) -> None:
        """Set the accumulated PD targets (ACTUATED_JOINTS order, clamped to the joint range)."""
        self.agent.set_actuated_targets(torch.as_tensor(target13, dtype=torch.float32, device=self.device), env_idx)
