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
from mani_skill.utils import common, sapien_utils
from mani_skill.utils.registration import register_env
from mani_skill.utils.scene_builder.table import TableSceneBuilder
from mani_skill.utils.structs.types import SceneConfig, SimConfig

from adadex.envs.agent import AGENT_UID, XArm7AbilityFixed, actuated_limits
from adadex.envs.fresh_scene import FreshPhysxScene
from adadex.envs.object_placement import START_CHECKS, START_PENETRATION_MAX, ObjectPlacement
from adadex.envs.objects import GraspObject
from adadex.envs.registry import resolve_task
from adadex.envs.spec import CONTROL_FREQ, HORIZON, POS_NOISE_MAX, SUCCESS_LIFT, YAW_NOISE_MAX_DEG
from adadex.envs.state_fetch import QVEL_GUARD, StateFetch, relative_state
from adadex.geometry import pose_estimate_error
from adadex.robot import ACTUATED_JOINTS, FINGERS, REFERENCE_JOINTS, ROBOT_BASE_POSITION, expand_hand

ENV_ID = "AdaDexGrasp-v0"

# ---- project choices (docs/envs.md) ------------------------------------------------------------
SIM_FREQ = 100  # Hz; 5 PhysX steps per 20 Hz control step
SOLVER_POSITION_ITERATIONS = 20  # ManiSkill's note: ">= 20 preferred for stable grasps" (default 15)
SOLVER_VELOCITY_ITERATIONS = 1
CONTACT_FORCE_THRESHOLD = 0.1  # N: a finger "touches" when |F(finger link, object)| exceeds this
NAN_POLICIES = ("raise", "terminate")
ESTIMATE_STREAM = 0x0B7E  # pose_estimate_noise's error stream: numpy's rng of [the episode's seed, this]


class NonFiniteStateError(RuntimeError):
    """The physics state went NaN/inf; the message names the sub-env(s) and the step."""


@register_env(ENV_ID, max_episode_steps=HORIZON)
class AdaDexGraspEnv(ObjectPlacement, FreshPhysxScene, StateFetch, BaseEnv):
    SUPPORTED_ROBOTS = [AGENT_UID]
    SUPPORTED_REWARD_MODES = ("dense", "normalized_dense", "sparse", "none")
    agent: XArm7AbilityFixed

    def __init__(
        self,
        *args,
        task: str = "sugar_pose2",
        reference=None,
        reward_cfg=None,
        horizon: int = HORIZON,
        control_freq: int = CONTROL_FREQ,
        pos_noise_max: float = POS_NOISE_MAX,
        yaw_noise_max_deg: float = YAW_NOISE_MAX_DEG,
        contact_force_threshold: float = CONTACT_FORCE_THRESHOLD,
        success_lift: float = SUCCESS_LIFT,
        nan_policy: str = "raise",
        use_ycb: bool | None = None,
        robot_uids: str = AGENT_UID,
        fast: bool = True,
        object_centric: bool = False,
        edit_rule: str | None = None,
        start_penetration_max: float | None = START_PENETRATION_MAX,
        start_check: str = "redraw",
        observe_reward_state: bool = False,
        pose_estimate_noise: tuple[float, float] | None = None,
        **kwargs,
    ):
        if nan_policy not in NAN_POLICIES:
            raise ValueError(f"nan_policy must be one of {NAN_POLICIES}, got {nan_policy!r}")
        if not (0.0 <= float(pos_noise_max) < math.inf and 0.0 <= float(yaw_noise_max_deg) <= 180.0):
            raise ValueError(f"pose noise range: need 0 <= pos_noise_max (m) and 0 <= yaw_noise_max_deg <= 180, "
                             f"got {pos_noise_max}, {yaw_noise_max_deg}")
        if SIM_FREQ % control_freq != 0:
            raise ValueError(f"control_freq {control_freq} must divide the sim frequency {SIM_FREQ} Hz")
        self.task = task
        self.object_name, self.reference = resolve_task(task, reference)
        self.object_centric = bool(object_centric)
        self.edit_rule = None  # an edit policy's EditRule (edit_rule.npz): the object-centric move applies its edit
        if edit_rule is not None:
            from adadex.retarget.edit import EditRule

            if not self.object_centric:
                raise ValueError("edit_rule needs object_centric=True (its edit is applied with the object-centric move)")
            self.edit_rule = EditRule.load(edit_rule)
            if self.edit_rule.reference_hash != self.reference.content_hash():
                raise ValueError(f"edit rule {edit_rule} was trained on reference {self.edit_rule.reference_hash}, "
                                 f"not on this env's ({self.reference.content_hash()})")
        # [ours] the object-centric move (and an edit rule's edit) planned from a pose estimate: the true initial pose
        # plus Gaussian error of std (mm per horizontal axis, deg of yaw), drawn from the episode's seed alone
        mm, deg = (float(v) for v in (pose_estimate_noise or (0.0, 0.0)))
        if not (mm >= 0 and deg >= 0) or ((mm or deg) and not self.object_centric):
            raise ValueError(f"pose_estimate_noise must be [mm, deg], both >= 0, with object_centric=True (the estimate "
                             f"moves the reference), got {pose_estimate_noise} (object_centric={self.object_centric})")
        self.pose_estimate_noise = (mm / 1000.0, math.radians(deg))
        self.reward_cfg = reward_cfg
        self.horizon = int(horizon)
        self._control_freq = int(control_freq)
        self.pos_noise_max = float(pos_noise_max)
        self.yaw_noise_max = math.radians(float(yaw_noise_max_deg))
        self.contact_force_threshold = float(contact_force_threshold)
        self.success_lift = float(success_lift)
        self.nan_policy = nan_policy
        if start_penetration_max is not None and not float(start_penetration_max) >= 0:
            raise ValueError(f"start_penetration_max must be >= 0 (m) or None, got {start_penetration_max}")
        self.start_penetration_max = None if start_penetration_max is None else float(start_penetration_max)
        if start_check not in START_CHECKS:
            raise ValueError(f"start_check must be one of {START_CHECKS}, got {start_check!r}")
        self.start_check = start_check
        self.start_redraws = 0  # poses drawn again at the last reset (sub-env 0 on CPU; 0 where unchecked)
        self.start_redraws_total = 0  # since the env was built
        self.start_violations = 0  # start_check "count": 1 when the last reset's object started inside the robot
        self.start_violations_total = 0
        self._use_ycb = use_ycb
        self.reward = None
        self._sigma_value: float | torch.Tensor = 0.0
        self._contact_query = None
        self._state_cache = None
        self.fast = bool(fast)
        # [ours] append the trajectory reward's episode state, (best matched frame + 1) / frames used, to the
        # observation, so that the reward is Markov in what the policy sees (R_t pays only past that frame).
        # False (the default of the bare env): the 124-dim observation that earlier checkpoints were trained on.
        self.observe_reward_state = bool(observe_reward_state)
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
        self.set_start_qpos(ref.qpos[0])  # robot start: reference frame 0
        self._ref_obj_pose0 = torch.tensor(ref.object_pose[0], dtype=torch.float32, device=dev)
        self.obj_init_pose = self._ref_obj_pose0.expand(n, 7).clone()
        self._sigma = torch.zeros(n, device=dev)
        self.set_pose_noise(self._sigma_value)
        self._sapien_to_reference = torch.tensor(
            [self.agent.sapien_joint_names.index(j) for j in REFERENCE_JOINTS], device=dev
        )
        self._finger_links = [self.agent.finger_links[f] for f in FINGERS]
        self._contact_query = None
        self._state_cache = None
        # The reference's actuated joints at each control step ([B, horizon, 13]): the residual action's
        # base; per sub-env because the object-centric reference moves with each object's initial pose.
        from adadex.envs.registry import reference_schedule

        idx13 = [REFERENCE_JOINTS.index(j) for j in ACTUATED_JOINTS]
        sched = np.asarray(ref.qpos)[reference_schedule(ref, self.horizon, control_freq=self._control_freq)][:, idx13]
        self._ref_targets0 = torch.tensor(sched, dtype=torch.float32, device=dev)
        self._ref_targets = self._ref_targets0.expand(n, -1, -1).clone()
        self._setup_fast_path()
        # History independence (docs/envs.md): the scene was just built, so the next reset keeps it; the
        # kinematic actors' (the table's) construction poses are restored at every later reset.
        self._physx_fresh = True
        self._kinematic_poses = [
            (b.entity, b.entity.pose) for a in self.scene.actors.values() if a.px_body_type == "kinematic" for b in a._bodies
        ] if not self.gpu_sim_enabled else []
        if self.reward_cfg is not None and self.reward is None:
            from adadex.rewards import build_reward  # lazy: envs work without the rewards package

            self.reward = build_reward(self.reward_cfg, self.reference, num_envs=n, device=dev, horizon=self.horizon)

    def reset(self, seed=None, options=None):
        try:
            obs, info = super().reset(seed=seed, options=options)
            if not self.gpu_sim_enabled:  # PhysX drive targets = the controller's reset targets (the first
                # action overwrites them before any simulation; no drive target of the last episode stays)
                self.agent.write_drive_targets(self.agent.actuated_targets())
            return obs, info
        finally:
            if getattr(self, "scene", None) is not None:
                self.scene.adadex_reset_idx = None

    # ---- episode ------------------------------------------------------------------------------
    def _initialize_episode(self, env_idx: torch.Tensor, options: dict):
        with torch.device(self.device):
            b = len(env_idx)
            self.agent.reset(self._init_qpos.expand(b, -1))
            self.scene.adadex_reset_idx = env_idx
            sigma = self._sigma[env_idx]
            given = (options or {}).get("obj_pose")
            pose = self._initial_object_pose(b, sigma, given)
            self.obj_init_pose[env_idx] = pose
            if self.reward is not None:
                self.reward.reset(env_idx)
            elif self.observe_reward_state:
                self._reward_state_tracker().reset(env_idx)
            if self.object_centric:
                self._move_reference(env_idx, pose)

    def _move_reference(self, env_idx: torch.Tensor, pose: torch.Tensor) -> None:
        """Object-centric reference: the per-sub-env joint targets of the reference moved rigidly with
        each object's initial pose (arm IK per reset, ~20 ms on CPU; adadex.retarget.edit)."""
        from adadex.envs.registry import reference_schedule
        from adadex.retarget.edit import edit_and_move, object_shift, transform_reference

        idx13 = [REFERENCE_JOINTS.index(j) for j in ACTUATED_JOINTS]
        sched = reference_schedule(self.reference, self.horizon, control_freq=self._control_freq)
        for row, i in enumerate(env_idx.tolist()):
            dxy, yaw = object_shift(self.reference, pose[row].cpu().numpy().astype(np.float64))
            if any(self.pose_estimate_noise):  # planned from the estimate, not the true pose
                e_xy, e_yaw = pose_estimate_error([self._episode_seed[i], ESTIMATE_STREAM], *self.pose_estimate_noise)
                dxy, yaw = dxy + e_xy, float(yaw + e_yaw)
            if self.edit_rule is not None:  # the edit policy's edit for this pose, then the move
                moved = edit_and_move(self.reference, self.edit_rule.edit_for(dxy, yaw), dxy, yaw)
            elif np.abs(dxy).max() < 1e-6 and abs(yaw) < 1e-6:
                self._ref_targets[i] = self._ref_targets0
                continue
            else:
                moved = transform_reference(self.reference, dxy, yaw)
            self._ref_targets[i] = torch.as_tensor(moved.qpos[sched][:, idx13], dtype=torch.float32, device=self.device)

    def set_start_qpos(self, q17) -> None:
        """Start the robot at `q17` (REFERENCE_JOINTS order; actuated values clamped into the target range, mimic
        re-derived) from the next reset on. The env starts it at the reference's frame 0; the reference refiner
        moves the start with a candidate whose edit turns the hand's whole path (grasp_yaw), its first frame too."""
        lo, hi = actuated_limits()
        q17 = np.asarray(q17, dtype=np.float64)
        act = np.clip(q17[[REFERENCE_JOINTS.index(j) for j in ACTUATED_JOINTS]], lo, hi)
        q17 = np.concatenate([act[:7], expand_hand(act[7:])])
        self._init_qpos17 = torch.tensor(q17, dtype=torch.float32, device=self.device)
        self._init_qpos = self.agent.qpos17_to_sapien(self._init_qpos17)

    def reference_targets(self, offset: int = 0) -> torch.Tensor:
        """[B, 13] the (object-centric, when enabled) reference's actuated joints at the current step
        (+ `offset` steps, held at the last)."""
        t = (self._elapsed_steps.reshape(-1).long() + int(offset)).clamp(0, self.horizon - 1).to(self._ref_targets.device)
        return self._ref_targets[torch.arange(self.num_envs, device=t.device), t]

    # ---- observations -------------------------------------------------------------------------
    _EXTRA_KEYS = (("hand_pose", 7), ("tip_poses", 35), ("obj_pose", 7), ("obj_vel", 6), ("tip_to_obj", 15),
                   ("contacts", 5), ("obj_lift", 1), ("progress", 1))

    def reward_state(self) -> torch.Tensor:
        """[B, 1] the trajectory reward's episode state as observed: (best matched frame + 1) / frames used,
        0 before any frame matched, 1 once the last one did (zeros without a dense reward). It is the best
        frame before this step's reward (the reward that follows is a function of it and of the observed
        fingertip and object poses), in the fast and in ManiSkill's own observation path alike."""
        follow = self._reward_state_tracker()
        if follow is None:
            return torch.zeros(self.num_envs, 1, device=self.device)
        best = follow.best_k.to(device=self.device, dtype=torch.float32)
        return ((best + 1.0) / float(follow.num_frames)).reshape(self.num_envs, 1)

    def _reward_state_tracker(self):
        """The trajectory term's tracker: the dense reward's own, or (sparse reward, as the skill protocol and
        deployment run) one with the paper's constants on this env's reference, advanced once per step where
        the sparse reward is computed (after the observation, as the dense reward is)."""
        if self.reward is not None:
            return getattr(self.reward, "follow", None)
        if not self.observe_reward_state:
            return None
        tr = getattr(self, "_follow_for_obs", None)
        if tr is None or tr.num_envs != self.num_envs:
            from adadex.rewards import RewardConfig
            from adadex.rewards.trajectory_following import TrajectoryFollowing

            c = RewardConfig()
            tips = torch.as_tensor(np.asarray(self.reference.fingertip_rel_obj), dtype=torch.float32, device=self.device)
            tr = self._follow_for_obs = TrajectoryFollowing(tips, self.num_envs, c.a1, c.a2, c.eta, c.b, c.eps)
        return tr

    def _advance_obs_tracker(self, info: dict) -> None:
        if self.reward is None and self.observe_reward_state:
            self._reward_state_tracker().compute(info["tip_rel_obj"])

    @property
    def _extra_keys(self) -> tuple[tuple[str, int], ...]:
        return self._EXTRA_KEYS + ((("reward_state", 1),) if self.observe_reward_state else ())

    def _flat_state_obs(self) -> torch.Tensor | None:
        """[1, 124] flattened state observation straight from the CPU fast fetch (None elsewhere); [1, 125]
        with observe_reward_state."""
        st = self._fetch_state()
        obs = st.get("obs")
        if obs is None:
            return None
        c = self.agent.controller.controllers
        src = st["target_src"]
        if src[0] is not c["arm"]._target_qpos or src[1] is not c["hand"]._target_qpos:  # targets set since
            obs = torch.cat([obs[:, :34], self.agent.actuated_targets(), obs[:, 47:]], -1)
        if self.observe_reward_state:
            obs = torch.cat([obs, self.reward_state()], -1)
        return obs

    def _get_obs_state_dict(self, info: dict):
        flat = self._flat_state_obs()
        if flat is None:
            return super()._get_obs_state_dict(info)
        keys = self._extra_keys
        parts = flat.split((17, 17, 13) + tuple(n for _, n in keys), -1)
        return dict(
            agent=dict(zip(("qpos", "qvel", "target"), parts[:3])),
            extra={k: p for (k, _), p in zip(keys, parts[3:])},
        )

    def _get_obs_agent(self):
        st = self._fetch_state()
        return dict(qpos=st["qpos"], qvel=st["qvel"], target=self.agent.actuated_targets())

    def _world_poses(self) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """(tips [B,5,7], hand base [B,7], object [B,7]) world poses, read once per step."""
        bodies = self._fetch_state()["bodies"]
        return bodies[:, :5], bodies[:, 5], bodies[:, 6]

    def _relative(self) -> dict[str, torch.Tensor]:
        """Frame changes of the step's state, batched: rel_obj [B,6,7] (tips, hand base in the object
        frame), rel_base [B,7,7] (tips, hand base, object in the arm-base frame), vel_base [B,6]."""
        st = self._fetch_state()
        if "rel_obj" not in st:
            st["rel_obj"], st["rel_base"], st["vel_base"] = relative_state(st["bodies"], st["obj_vel"])
        return st

    def _get_obs_extra(self, info: dict):
        st = self._relative()
        rel = st["rel_base"]
        vel = st["vel_base"]
        b = rel.shape[0]
        tips, obj = rel[:, :5], rel[:, 6]
        extra = dict(
            hand_pose=rel[:, 5],
            tip_poses=tips.reshape(b, 35),
            obj_pose=obj,
            obj_vel=vel,
            tip_to_obj=(tips[..., :3] - obj[:, None, :3]).reshape(b, 15),
            contacts=info["contacts"].float(),
            obj_lift=info["obj_lift"][:, None],
            progress=(info["elapsed_steps"].float() / self.horizon).reshape(b, 1),
        )
        if self.observe_reward_state:
            extra["reward_state"] = self.reward_state()
        return extra

    # ---- contacts -----------------------------------------------------------------------------
    def finger_contact_forces(self) -> torch.Tensor:
        """[B, 5] largest contact-force magnitude (N) between each finger's L1/L2 links and the object."""
        links = [lk for pair in self._finger_links for lk in pair]  # 10 links, finger-major
        n = self.num_envs
        if self.gpu_sim_enabled:
            # One PhysX GPU pair query (10 links x object, every sub-env), built once per reconfigure.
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
    def _check_finite(self, obj_pose: torch.Tensor, qpos: torch.Tensor, known_finite: bool | None = None,
                      qvel: torch.Tensor | None = None) -> torch.Tensor:
        """[B] bool: sub-envs whose state is NaN/inf or blown up (|qvel| >= QVEL_GUARD)."""
        if known_finite:
            return torch.zeros(obj_pose.shape[0], dtype=torch.bool, device=obj_pose.device)
        bad = ~(torch.isfinite(obj_pose).all(-1) & torch.isfinite(qpos).all(-1))
        if qvel is not None:
            bad = bad | ~(qvel.abs() < QVEL_GUARD).all(-1)  # NaN compares False: counted too
        if self.nan_policy == "raise" and bool(bad.any()):
            idx = torch.nonzero(bad).flatten().tolist()
            step = self._elapsed_steps.reshape(-1)[idx[0]].item()
            raise NonFiniteStateError(
                f"{ENV_ID} task {self.task!r}: non-finite physics state in sub-env(s) {idx[:8]} at step {int(step)}"
            )
        return bad

    def evaluate(self) -> dict[str, Any]:
        self._state_cache = None
        st = self._fetch_state()
        if "info" in st:  # CPU fast path, finite state: computed in the fetch
            return dict(st["info"])
        bodies = st["bodies"]
        obj_pose = bodies[:, 6]
        bad = self._check_finite(obj_pose, st["qpos"], st["finite"], st["qvel"])
        rel = self._relative()["rel_obj"]  # tips + hand base in the object frame
        lift = obj_pose[:, 2] - self.obj_init_pose[:, 2]
        if not st["finite"]:
            rel, lift = torch.nan_to_num(rel), torch.nan_to_num(lift)
            if bool(bad.any()):  # blown-up rows: finite but huge numbers -> zeros as well
                rel, lift = rel.clone(), lift.clone()
                rel[bad], lift[bad] = 0.0, 0.0
                obj_pose = torch.where(bad[:, None], self.obj_init_pose, obj_pose)
        info = dict(
            success=(lift >= self.success_lift) & ~bad,
            fail=bad,
            obj_lift=lift,
            contacts=st["force"] > self.contact_force_threshold,
            tip_rel_obj=rel[:, :5],
            palm_rel_obj=rel[:, 5],
            obj_pose=obj_pose,
            obj_init_pose=self.obj_init_pose.clone(),
            elapsed_steps=self._elapsed_steps.clone(),
        )
        info["tip_dist_pregrasp"] = self._tip_dist_pregrasp(info["tip_rel_obj"])
        return info

    def _tip_dist_pregrasp(self, tip_rel_obj: torch.Tensor) -> torch.Tensor:
        """[B] sum over the 5 fingertips of the distance (m, object frame) to the reference's pre-grasp
        fingertips: the quantity of the paper's trajectory-following vs mapping figure."""
        ref = getattr(self, "_pregrasp_tips", None)
        if ref is None or ref.device != tip_rel_obj.device:
            r = self.reference
            ref = torch.as_tensor(r.fingertip_rel_obj[r.pregrasp_index, :, :3], dtype=tip_rel_obj.dtype,
                                  device=tip_rel_obj.device)
            self._pregrasp_tips = ref
        return (tip_rel_obj[..., :3] - ref).norm(dim=-1).sum(-1)

    # ---- lean step ----------------------------------------------------------------------------
    def _control_step_physics(self) -> None:
        """One control step of physics toward the controller's current targets (the lean step's sub-steps)."""
        px = self.scene.px
        if self.gpu_sim_enabled:
            px.gpu_apply_articulation_target_position()
        self._before_control_step()
        for _ in range(self._sim_steps_per_control):
            px.step()
        self._after_control_step()
        if self.gpu_sim_enabled:
            self.scene._gpu_fetch_all()

    def hold_last_command(self, steps: int) -> dict[str, Any]:
        """Run `steps` control steps with no new action (every joint target stays the last one commanded, whatever
        the action space), then return evaluate()'s info: does the grasp keep the object up after the episode?
        The test protocol's hold (eval.hold_s); the step counter, reward and observation do not move."""
        if steps < 0:
            raise ValueError(f"hold_last_command: steps must be >= 0, got {steps}")
        for _ in range(int(steps)):
            self._control_step_physics()
        return self.evaluate()

    def step(self, action):
        """BaseEnv.step with the same semantics, minus its generic plumbing (fast=True, state obs). The NaN
        policy's clean-up and residual actions are wrappers (adadex.envs.wrappers, applied by make_env).

        Same order as ManiSkill 3.0.1: set action -> sim sub-steps -> elapsed += 1 -> info -> obs ->
        reward -> flatten; terminated = success | fail. Anything else (dict / None actions, other obs
        modes, fast=False) goes through BaseEnv.step.
        """
        if not (self._fast_step_ok and self._obs_mode in ("state", "state_dict") and isinstance(action, (torch.Tensor, np.ndarray))):
            return super().step(action)
        if not isinstance(action, torch.Tensor) or action.device != self.device or action.dtype == torch.float64:
            action = common.to_tensor(action, device=self.device)
        if self.num_envs == 1 and action.shape == self._orig_single_action_space.shape:
            action = action[None]
        self.agent.set_action(action)
        self._control_step_physics()
        self._elapsed_steps += 1
        info = self.get_info()
        flat = self._flat_state_obs() if self._obs_mode == "state" else None
        if flat is not None:  # CPU fast path: the reward terms read info only
            obs = flat
            reward = self.get_reward(obs=obs, action=action, info=info)
        else:
            obs = self._get_obs_state_dict(info)
            reward = self.get_reward(obs=obs, action=action, info=info)
            if self._obs_mode == "state":
                obs = torch.cat([*obs["agent"].values(), *obs["extra"].values()], -1)
        st = self._state_cache
        if flat is not None and st is not None and info.get("success") is st["info"]["success"]:
            terminated, truncated = st["terminated"], st["truncated"]  # CPU fast path: success | False, False
        else:
            terminated = torch.logical_or(info["success"], info["fail"])
            truncated = torch.zeros(self.num_envs, dtype=torch.bool, device=self.device)
        self._last_obs = obs
        return obs, reward, terminated, truncated, info

    def compute_sparse_reward(self, obs: Any, action: torch.Tensor, info: dict):
        self._advance_obs_tracker(info)
        st = self._state_cache
        if st is not None and "info" in st and info.get("success") is st["info"]["success"]:
            return st["sparse_reward"]  # CPU fast path: success - fail, computed in the fetch
        return super().compute_sparse_reward(obs=obs, action=action, info=info)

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

    def place_robot(self, q17) -> None:
        """Put the robot at `q17` (REFERENCE_JOINTS order) now, after a reset, holding it there (PD targets): the
        start of a reference moved with the drawn object pose, which only exists once the pose is drawn."""
        q = torch.as_tensor(np.asarray(q17, dtype=np.float32), device=self.device)
        self.agent.reset(self.agent.qpos17_to_sapien(q)[None])
        self.set_actuated_targets(q[[REFERENCE_JOINTS.index(j) for j in ACTUATED_JOINTS]][None])
        self._state_cache = None  # the next read sees the robot where it now is
