"""Where an episode's object starts: the pose range and its noise factor, a given pose, the start check.

A mixin of `AdaDexGraspEnv` (adadex.envs.grasp_env): draws the initial object pose of each reset (U(-1, 1) x sigma x
the range about the reference's pose), checks that the object does not start inside the robot (redraw or count),
and puts the object at a given pose (a reset option, `set_object_pose`).
"""

from __future__ import annotations

from typing import Any

import sapien
import torch
from mani_skill.utils.structs.pose import Pose

from adadex.envs.state_fetch import _quat_mul

# ---- project choices (docs/envs.md) ------------------------------------------------------------
REST_CLEARANCE = 1e-4  # m above the table at reset (the object settles onto it, < 1 mm)
# A perturbed initial pose (sigma > 0) whose object would start inside the robot (the robot's contact with it
# deeper than this, m, at the first PhysX step) is drawn again, up to START_REDRAWS times: without it 0-17 % of
# the sigma = 1 test poses of an env put the object into the hand's fingers at reset and PhysX throws it away in
# the first step, whatever the policy does (docs/envs.md, "Initial poses inside the robot"). None: no check.
START_PENETRATION_MAX = 1e-3
START_REDRAWS = 50
# What the start check does with a pose whose object starts inside the robot: draw it again ("redraw", for the
# references whose first frame is the demo's, a few cm from the object) or keep it and count it ("count": an
# assertion for a start clear of the whole range, adadex.retarget.preapproach; start_violations, 0 expected).
START_CHECKS = ("redraw", "count")


class ObjectPlacement:
    """The initial object pose of `AdaDexGraspEnv`'s episodes (the env sets _sigma, _ref_obj_pose0, obj, agent)."""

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

    def _initial_object_pose(self, b: int, sigma: torch.Tensor, given: Any) -> torch.Tensor:
        """The initial object poses [b, 7] of the sub-envs being reset, the object put there at rest: `given` (the
        reset option obj_pose) or drawn from the range at `sigma`, then the start check (a drawn pose whose object
        starts inside the robot is drawn again or counted, START_CHECKS)."""
        self.start_redraws = self.start_violations = 0
        if given is not None:  # an episode from a given initial pose (a pose estimate's, a replayed test pose)
            pose = self._given_pose(given, b)
            self._set_object(pose)
        else:
            pose = self._place_object(sigma)
        if given is None and self._checks_start(sigma):
            for _ in range(START_REDRAWS):
                if self._start_penetration() <= self.start_penetration_max:
                    break
                if self.start_check == "count":
                    self.start_violations = 1
                    break
                self.agent.reset(self._init_qpos.expand(b, -1))
                pose = self._place_object(sigma)
                self.start_redraws += 1
            self.start_redraws_total += self.start_redraws
            self.start_violations_total += self.start_violations
            # the probe stepped PhysX: the episode starts from a fresh scene in the reset state (the same
            # scene an unchecked reset of this pose gives), whatever the number of draws
            self._renew_physx_scene()
            self.agent.reset(self._init_qpos.expand(b, -1))
            self._set_object(pose)
        return pose

    def _given_pose(self, pose7: Any, b: int) -> torch.Tensor:
        """reset(options={"obj_pose": ...}): the initial pose [7] or [b, 7] (world, pos + quat wxyz) as [b, 7], its
        quaternion normalised; ValueError names a bad one. Not checked against the robot's start (a given pose is
        the caller's: a test pose already checked, or an estimate of one)."""
        return self._unit_pose(self._pose_rows(pose7, b, "reset option obj_pose"), b, "reset option obj_pose")

    def _pose_rows(self, pose7: Any, rows: int, what: str) -> torch.Tensor:
        """`pose7` as a [1 | rows, 7] float tensor on the env's device; ValueError (naming `what`) for another shape."""
        pose = torch.as_tensor(pose7, dtype=torch.float32, device=self.device)
        pose = pose.reshape(1, 7) if pose.shape == (7,) else pose
        if pose.ndim != 2 or pose.shape[1] != 7 or pose.shape[0] not in (1, rows):
            raise ValueError(f"{what} must be [7] or [{rows}, 7], got {list(pose.shape)}")
        return pose

    @staticmethod
    def _unit_pose(pose: torch.Tensor, rows: int, what: str) -> torch.Tensor:
        """[rows, 7] poses with unit quaternions from [1 | rows, 7]; ValueError (naming `what`) for a non-finite value
        or a zero quaternion."""
        qn = pose[:, 3:].norm(dim=-1, keepdim=True)
        if not (torch.isfinite(pose).all() and bool((qn > 1e-6).all())):
            raise ValueError(f"{what} must be finite with a non-zero quaternion")
        return torch.cat([pose[:, :3], pose[:, 3:] / qn], -1).expand(rows, 7).clone()

    def _place_object(self, sigma: torch.Tensor) -> torch.Tensor:
        """Draw the initial object poses of the sub-envs being reset (U(-1, 1) x sigma x the range, about the
        reference's pose) and put the object there at rest; returns them ([b, 7])."""
        pose = self.pose_in_range(torch.rand(len(sigma), 3) * 2 - 1, sigma)
        self._set_object(pose)
        return pose

    def pose_in_range(self, u: torch.Tensor, scale: torch.Tensor) -> torch.Tensor:
        """Object poses [b, 7] at rest on the table, moved from the reference's by fractions `u` [b, 3] (x, y, yaw
        in [-1, 1]) of the pose range times `scale` [b] (the reset's sigma)."""
        b = len(scale)
        xy = self._ref_obj_pose0[:2].expand(b, 2) + u[:, :2] * (scale * self.pos_noise_max)[:, None]
        yaw = u[:, 2] * scale * self.yaw_noise_max
        q_yaw = torch.stack([torch.cos(yaw / 2), torch.zeros(b), torch.zeros(b), torch.sin(yaw / 2)], -1)
        q = _quat_mul(q_yaw, self._ref_obj_pose0[3:].expand(b, 4))
        q = q / q.norm(dim=-1, keepdim=True)
        z = self.grasp_object.rest_z(q) + REST_CLEARANCE
        return torch.cat([xy, z[:, None], q], -1)

    def _set_object(self, pose: torch.Tensor) -> None:
        b = pose.shape[0]
        self.obj.set_pose(Pose.create(pose))
        self.obj.set_linear_velocity(torch.zeros(b, 3))
        self.obj.set_angular_velocity(torch.zeros(b, 3))

    def _checks_start(self, sigma: torch.Tensor) -> bool:
        """The start check runs on the CPU sim (one sub-env), for a perturbed pose; the reference's own pose
        (sigma 0) is where the demo started, clear of the robot by construction."""
        return (self.start_penetration_max is not None and not self.gpu_sim_enabled and self.renew_physx_scene
                and self.num_envs == 1 and bool((sigma > 0).any()))

    def _start_penetration(self) -> float:
        """How deep (m, >= 0) the robot's links reach into the object: the contacts of one PhysX step from the
        current state (the table's contacts do not count). The step changes the state: the caller restores it."""
        return max(0.0, -self.start_separation())

    def start_separation(self) -> float:
        """The smallest signed distance (m; < 0: inside) between the robot's links and the object, from the contacts
        of one PhysX step from the current state; PhysX reports pairs closer than the contact offset (SceneConfig,
        2 cm), so farther apart reads as that offset. The step changes the state: the caller restores it."""
        px = self.scene.px
        px.step()
        obj = set(self.obj._bodies)
        sep = float(self.sim_config.scene_config.contact_offset)
        for c in px.get_contacts():
            b0, b1 = c.bodies
            if (b0 in obj) == (b1 in obj):
                continue
            other = b1 if b0 in obj else b0
            if not isinstance(other, sapien.physx.PhysxArticulationLinkComponent) or not c.points:
                continue
            sep = min(sep, min(float(pt.separation) for pt in c.points))
        return sep

    def set_object_pose(self, pose7: torch.Tensor, env_idx: torch.Tensor | None = None) -> None:
        """Put the object at `pose7` (world, pos + quat wxyz; [7] or [len(env_idx) | 1, 7]) at rest.

        For those sub-envs (default all) `obj_init_pose` becomes the new pose (the lift is measured from
        it) and the reward's per-episode state is reset, as at the start of an episode. The robot and the
        step counter are left as they are. Call get_obs() afterwards for the observation.
        """
        n = self.num_envs
        idx = (torch.arange(n, device=self.device) if env_idx is None
               else torch.as_tensor(env_idx, dtype=torch.long, device=self.device).reshape(-1))
        pose = self._pose_rows(pose7, len(idx), "set_object_pose: pose")
        if len(idx) == 0:
            return
        if bool(((idx < 0) | (idx >= n)).any()):
            raise ValueError(f"set_object_pose: env_idx out of range [0, {n})")
        pose = self._unit_pose(pose, len(idx), "set_object_pose: pose")
        zeros = torch.zeros(len(idx), 3, device=self.device)
        if self.gpu_sim_enabled:  # write only the chosen sub-envs' rows (as Actor.set_state does)
            prev = self.scene._reset_mask.clone()
            self.scene._reset_mask[:] = False
            self.scene._reset_mask[idx] = True
            try:
                self.obj.set_pose(Pose.create(pose))
                self.obj.set_linear_velocity(zeros)
                self.obj.set_angular_velocity(zeros)
            finally:
                self.scene._reset_mask = prev
            self.scene._gpu_apply_all()
            self.scene._gpu_fetch_all()
        else:
            self.obj.set_pose(Pose.create(pose))
            self.obj.set_linear_velocity(zeros)
            self.obj.set_angular_velocity(zeros)
        self.obj_init_pose[idx] = pose
        if self.reward is not None:
            self.reward.reset(idx)
        elif self.observe_reward_state:
            self._reward_state_tracker().reset(idx)
        self._state_cache = None
