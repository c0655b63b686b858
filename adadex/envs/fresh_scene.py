"""Episodes that do not depend on the ones before them (docs/envs.md, "Episodes do not depend on the previous one").

On the CPU sim, writing poses and velocities at a reset does not reset PhysX; `FreshPhysxScene` moves the scene's
entities into a newly created PhysX scene at every reset instead. A mixin of `AdaDexGraspEnv`
(adadex.envs.grasp_env), ahead of ManiSkill's BaseEnv, whose `_clear_sim_state` hook it extends.
"""

from __future__ import annotations

import numpy as np
import sapien


class FreshPhysxScene:
    """CPU: every reset of `AdaDexGraspEnv` starts from a newly created PhysX scene."""

    renew_physx_scene: bool = True  # CPU: every reset starts from a newly created PhysX scene (False: old behaviour)

    def _clear_sim_state(self):
        """BaseEnv.reset calls this before the agent / episode initialisation (also for reset_to_env_states)."""
        if not self.gpu_sim_enabled and self.renew_physx_scene:
            if not getattr(self, "_physx_fresh", False):
                self._renew_physx_scene()
            self._physx_fresh = False
        super()._clear_sim_state()

    def _renew_physx_scene(self) -> None:
        """CPU: make the next episode independent of everything simulated before it.

        Writing poses and velocities does not reset PhysX. State that survives it (measured, docs/envs.md):
        (1) each body's sleep bookkeeping (wake counter, sleep velocity accumulators): the object falls
        asleep at another time; (2) the scene's contact-pair bookkeeping: the pairs of the next episode
        reuse pool slots in an order set by the earlier episodes, so the solver meets the same contacts in
        another order and returns other impulses; (3) the contact report of the last step, which the reset
        observation's finger-contact flags read. So every entity is moved, in its original insertion order, into
        a newly created PhysX scene (same config and timestep; the render system is kept), each dynamic
        body is put to sleep and woken (fresh sleep state), the articulations' joint accelerations are
        zeroed and the kinematic actors (the table) get their construction poses back. ~0.4 ms per reset
        on one CPU core; the bodies, articulations and every handle the env caches stay the same objects.
        """
        sub = self.scene.sub_scenes[0]
        old_px = sub.physx_system
        entities = list(sub.entities)
        for e in reversed(entities):
            sub.remove_entity(e)
        self._set_scene_config()  # this env's PhysX config (a global in SAPIEN another env may have changed)
        px = sapien.physx.PhysxCpuSystem()
        px.timestep = old_px.timestep
        systems = [px]
        try:
            systems.append(sub.render_system)
        except Exception:  # noqa: BLE001  (no render system in this scene)
            pass
        new = sapien.Scene(systems)
        for e in entities:
            new.add_entity(e)
        self.scene.sub_scenes[0] = new
        self.scene.px = px
        if getattr(self, "_viewer", None) is not None:
            self._viewer.set_scene(new)
        for body in px.rigid_dynamic_components:
            if not body.kinematic:
                body.put_to_sleep()
                body.wake_up()
        for art in self.scene.articulations.values():
            for a in art._objs:
                a.root.put_to_sleep()
                a.root.wake_up()
                a.set_qacc(np.zeros(a.dof, dtype=np.float32))
        for entity, pose in self._kinematic_poses:
            entity.pose = pose
        self._state_cache = None
