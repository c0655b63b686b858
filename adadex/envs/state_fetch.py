"""The env's per-step state: one fetch of the physics state per control step, and its frame maths.

Three fetch paths give the same dict (tests/test_envs_fastpath.py checks the CPU fast path bit for bit
against the plain one): `plain` through ManiSkill's struct wrappers (fast=False, the reference), `gpu` one
gather from PhysX's GPU rigid-body buffer, and `cpu` for one CPU sub-env, where all reads, the frame
changes, info, the flat observation and the sparse reward are computed in numpy into one buffer. A
performance module: `AdaDexGraspEnv` (adadex.envs.grasp_env) mixes `StateFetch` in and keeps ManiSkill's hooks.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch
from mani_skill.envs.sapien_env import BaseEnv

# A joint speed above this (rad/s) counts as a blown-up state, like NaN: an exploding PhysX state runs
# through finite 1e5..1e30 values for a step or two before it turns NaN (docs/envs.md). Normal
# contact transients stay below ~150 rad/s.
QVEL_GUARD = 1e3


# ---- pose maths of the per-step hot path ----------------------------------------------------------
# Quaternion products and rotation matrices as products with constant [16, k] tables: one outer product
# and one matmul instead of ~20 small ops, so the same code runs on torch (GPU, plain CPU path) and numpy
# (the CPU fast path), and a one-sub-env CPU step pays few per-op dispatches. This is a performance
# device, not a second rotation implementation: the general helpers are in adadex.geometry. Its floats
# differ from those (summation order), and the fast path is tested bit for bit against the plain path
# (tests/test_envs_fastpath.py), so both paths keep using these tables.


def _quat_mul_table(conj_a: bool) -> torch.Tensor:
    """[16, 4] M with (a (x) b) = (a[..., :, None] * b[..., None, :]).reshape(..., 16) @ M (Hamilton, wxyz)."""
    m = torch.zeros(4, 4, 4)  # [j (a), k (b), i (out)]
    for i, terms in enumerate(
        (((0, 0, 1), (1, 1, -1), (2, 2, -1), (3, 3, -1)),
         ((0, 1, 1), (1, 0, 1), (2, 3, 1), (3, 2, -1)),
         ((0, 2, 1), (1, 3, -1), (2, 0, 1), (3, 1, 1)),
         ((0, 3, 1), (1, 2, 1), (2, 1, -1), (3, 0, 1)))
    ):
        for j, k, sign in terms:
            m[j, k, i] = -sign if (conj_a and j > 0) else sign
    return m.reshape(16, 4)


def _quat_rot_table() -> torch.Tensor:
    """[16, 9] M with R(q) = (q[..., :, None] * q[..., None, :]).reshape(..., 16) @ M (unit q, wxyz)."""
    m = torch.zeros(4, 4, 3, 3)
    w, x, y, z = range(4)
    diag = {0: (1, 1, -1, -1), 1: (1, -1, 1, -1), 2: (1, -1, -1, 1)}
    for i, signs in diag.items():
        for k, sg in enumerate(signs):
            m[k, k, i, i] = sg
    for (i, j), (a, b, c, d, sign) in {
        (0, 1): (x, y, w, z, -1), (1, 0): (x, y, w, z, 1),
        (0, 2): (x, z, w, y, 1), (2, 0): (x, z, w, y, -1),
        (1, 2): (y, z, w, x, -1), (2, 1): (y, z, w, x, 1),
    }.items():
        m[a, b, i, j] = m[b, a, i, j] = 1.0  # 2 * a * b
        m[c, d, i, j] = m[d, c, i, j] = sign  # 2 * sign * c * d
    return m.reshape(16, 9)


_TABLES: dict = {}
_TABLE_MAKERS = {
    "mul": lambda: _quat_mul_table(False),
    # L(f) with conj(f) (x) q = q @ L(f): [4 (f), 16 (k*4 + i)]
    "conj_left": lambda: _quat_mul_table(True).reshape(4, 16),
    "rot": _quat_rot_table,
}


def _table(name: str, ref):
    """The constant table on ref's device / dtype (torch) or as float32 numpy (numpy ref)."""
    if isinstance(ref, np.ndarray):
        key = (name, "numpy")
        if key not in _TABLES:
            _TABLES[key] = _TABLE_MAKERS[name]().numpy().astype(np.float32)
    else:
        key = (name, ref.device, ref.dtype)
        if key not in _TABLES:
            _TABLES[key] = _TABLE_MAKERS[name]().to(device=ref.device, dtype=ref.dtype)
    return _TABLES[key]


def _outer16(a, b):
    return (a[..., :, None] * b[..., None, :]).reshape(a.shape[:-1] + (16,))


def _cat(xs, axis: int = -1):
    return np.concatenate(xs, axis) if isinstance(xs[0], np.ndarray) else torch.cat(xs, axis)


def _quat_mul(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """Hamilton product a (x) b (wxyz, broadcasting), by the table: the reset's yaw noise uses it, and
    geometry.quat_mul_torch would move the reset poses' last bits (and every seeded run after them)."""
    a, b = torch.broadcast_tensors(a, b)
    return _outer16(a, b) @ _table("mul", a)


def frame_inverse_ops(frames):
    """frames [N,7] -> (R [N,3,3], L [N,4,4]) with R^T v = v @ R and conj(q_frame) (x) q = q @ L.

    A handful of batched ops (torch, or numpy for the CPU fast path): with one sub-env on CPU the
    per-op dispatch cost, not the arithmetic, is what a control step pays for.
    """
    q = frames[:, 3:]
    n = q.shape[0]
    rot = (_outer16(q, q) @ _table("rot", q)).reshape(n, 3, 3)
    left = (q @ _table("conj_left", q)).reshape(n, 4, 4)
    return rot, left


def apply_frame_inverse(frame, rot, left, pose):
    """pose [N,K,7] (world) -> pose [N,K,7] in `frame` [N,7] given frame_inverse_ops(frame)."""
    p = (pose[..., :3] - frame[:, None, :3]) @ rot
    q = pose[..., 3:] @ left
    return _cat([p, q], -1)


def relative_state(bodies, obj_vel):
    """bodies [B,8,7] (5 tips, hand base, object, arm base; world), obj_vel [B,6] ->
    (rel_obj [B,6,7]: tips + hand base in the object frame, rel_base [B,7,7]: tips, hand base,
    object in the arm-base frame, vel_base [B,6]: object lin + ang velocity in the arm-base frame).
    Both frames in one broadcast pass (torch or numpy)."""
    b = bodies.shape[0]
    frames = bodies[:, 6:8]  # object, arm base
    rot, left = frame_inverse_ops(frames.reshape(2 * b, 7))
    rot, left = rot.reshape(b, 2, 3, 3), left.reshape(b, 2, 4, 4)
    x = bodies[:, None, :7]  # [B,1,7,7]
    rel = _cat([(x[..., :3] - frames[:, :, None, :3]) @ rot, x[..., 3:] @ left], -1)  # [B,2,7,7]
    vel_base = (obj_vel.reshape(b, 2, 3) @ rot[:, 1]).reshape(b, 6)  # R^T v
    return rel[:, 0, :6], rel[:, 1], vel_base


def relative_state_np1(poses: np.ndarray, vel: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """relative_state for one sub-env in numpy with fewer ops (the CPU fast path): poses [8,7],
    vel [6] float32 -> (rel_obj [6,7], rel_base [7,7], vel_base [6]); same maths, same tables."""
    frames = poses[6:8]  # object, arm base
    q = frames[:, 3:]
    rot = ((q[:, :, None] * q[:, None, :]).reshape(2, 16) @ _table("rot", q)).reshape(2, 3, 3)
    left = (q @ _table("conj_left", q)).reshape(2, 4, 4)
    x = poses[:7]
    pos = (x[None, :, :3] - frames[:, None, :3]) @ rot  # [2,7,3]
    quat = x[:, 3:] @ left  # [2,7,4]
    rel = np.concatenate([pos, quat], -1)
    return rel[0, :6], rel[1], (vel.reshape(2, 3) @ rot[1]).reshape(6)


def pose_in_frame(frame: torch.Tensor, pose: torch.Tensor) -> torch.Tensor:
    """frame [B,7], pose [B,7] or [B,K,7] (world, pos + wxyz) -> pose expressed in frame."""
    flat = pose.ndim == 2
    if flat:
        pose = pose[:, None]
    rot, left = frame_inverse_ops(frame)
    out = apply_frame_inverse(frame, rot, left, pose)
    return out[:, 0] if flat else out


# CPU fast fetch: one float32 buffer per step; every tensor handed out is a torch.from_numpy view of
# a slice of it (a numpy slice + from_numpy costs a third of a torch slice). Offsets of its parts:
_CPU_LAYOUT = (("qpos", 17), ("qvel", 17), ("target", 13), ("extra", 77), ("rel_obj", 42), ("bodies", 56),
               ("obj_vel", 6), ("force", 5), ("rel_base", 49), ("vel_base", 6), ("obj_init_pose", 7),
               ("tip_dist_pregrasp", 1), ("sparse_reward", 1))
_CPU_OFF: dict[str, tuple[int, int]] = {}
_o = 0
for _k, _n in _CPU_LAYOUT:
    _CPU_OFF[_k] = (_o, _o + _n)
    _o += _n
_CPU_LEN = _o
_CPU_SHAPES = {"bodies": (1, 8, 7), "rel_obj": (1, 6, 7), "rel_base": (1, 7, 7)}


class _CpuState(dict):
    """The CPU fast fetch: entries are views of the step's buffer, made on first access."""

    def __missing__(self, key):
        if key == "qq":
            a, b = 0, 34
        elif key in _CPU_OFF:
            a, b = _CPU_OFF[key]
        else:
            raise KeyError(key)
        x = dict.__getitem__(self, "buf")[:, a:b]
        x = torch.from_numpy(x.reshape(_CPU_SHAPES[key]) if key in _CPU_SHAPES else x)
        self[key] = x
        return x

    def __contains__(self, key) -> bool:
        return dict.__contains__(self, key) or key in _CPU_OFF or key == "qq"


class StateFetch:
    """Mixin of AdaDexGraspEnv: `_fetch_state()` and the handles it reads (set up by `_setup_fast_path`)."""

    # ---- per-step state: one fetch ------------------------------------------------------------
    # Body rows of `bodies`: 5 fingertips (thumb..pinky), hand base, object, arm base (robot root).
    _N_BODIES = 8

    def _setup_fast_path(self) -> None:
        """Cache the PhysX handles / index tensors the lean path reads (after every reconfigure)."""
        self.agent.fast = self.fast
        self.agent.setup_fast_control()
        links = [lk for pair in self._finger_links for lk in pair]  # 10 links, finger-major
        robot = self.agent.robot
        self._body_structs = [*self.agent.tip_links, self.agent.hand_base, self.obj, robot.root]
        if self.gpu_sim_enabled:
            self._gpu_body_idx = torch.stack([x._body_data_index for x in self._body_structs], 1)  # [B, 8]
            self._cpu_pose_src = None
        else:
            self._gpu_body_idx = None
            # Link poses: the link component's entity_pose; the object: its entity's pose (as ManiSkill reads them).
            self._cpu_pose_src = [x._objs[0] for x in self._body_structs]
            self._cpu_pose_is_entity = [x is self.obj for x in self._body_structs]
            self._cpu_art = robot._objs[0]
            self._cpu_obj_body = self.obj._bodies[0]
            perm = self._sapien_to_reference.cpu().numpy()
            self._cpu_perm2 = np.concatenate([perm, perm + len(perm)])  # over get_qpos | get_qvel
            r = self.reference
            self._pregrasp_tips_np = np.asarray(r.fingertip_rel_obj[r.pregrasp_index, :, :3], dtype=np.float32)
            self._cpu_const = dict(contact=np.float32(self.contact_force_threshold), lift=np.float32(self.success_lift),
                                   horizon=np.float32(self.horizon), false=np.zeros(1, bool))
            self._cpu_link_index = {lk._bodies[0]: i for i, lk in enumerate(links)}
        self._fast_step_ok = self.fast and all(
            getattr(type(self), h) is getattr(BaseEnv, h) for h in ("_before_simulation_step", "_after_simulation_step")
        )

    def _fetch_state(self) -> dict[str, Any]:
        """World-frame state, read once per step and cached until the next evaluate():
        qpos / qvel [B,17] (REFERENCE_JOINTS order), bodies [B,8,7], obj_vel [B,6] (lin, ang),
        force [B,5] (finger-object contact force, N), finite (True when known finite, else None)."""
        if self._state_cache is None:
            if not self.fast or (self.gpu_sim_enabled and self.scene.parallel_in_single_scene):
                self._state_cache = self._fetch_state_plain()
            elif self.gpu_sim_enabled:
                self._state_cache = self._fetch_state_gpu()
            else:
                self._state_cache = self._fetch_state_cpu()
        return self._state_cache

    def _fetch_state_plain(self) -> dict[str, Any]:
        """Through ManiSkill's struct wrappers (the reference path, fast=False)."""
        robot = self.agent.robot
        bodies = torch.stack([x.pose.raw_pose for x in self._body_structs[:7]] + [robot.pose.raw_pose], 1)
        perm = self._sapien_to_reference
        return dict(
            qpos=robot.get_qpos()[:, perm], qvel=robot.get_qvel()[:, perm], bodies=bodies,
            obj_vel=torch.cat([self.obj.linear_velocity, self.obj.angular_velocity], -1),
            force=self.finger_contact_forces(), finite=None,
        )

    def _fetch_state_gpu(self) -> dict[str, Any]:
        """One gather from PhysX's GPU rigid-body buffer (pose 0:7, linear 7:10, angular 10:13)."""
        data = self.scene.px.cuda_rigid_body_data.torch()[self._gpu_body_idx]  # [B, 8, 13]
        robot = self.agent.robot
        perm = self._sapien_to_reference
        return dict(
            qpos=robot.get_qpos()[:, perm], qvel=robot.get_qvel()[:, perm], bodies=data[..., :7],
            obj_vel=data[:, 6, 7:13], force=self.finger_contact_forces(), finite=None,
        )

    def _fetch_state_cpu(self) -> dict[str, Any]:
        """CPU, one sub-env: all PhysX reads, the frame changes, info, the flat observation and the
        sparse reward in numpy (its per-op cost is a fraction of torch's), written into one fresh
        float32 buffer (layout _CPU_LAYOUT) and one bool buffer; every tensor handed out views them.
        A non-finite state falls back to the torch path (nan_to_num, NaN policy) on the same numbers."""
        art, k = self._cpu_art, self._cpu_const
        poses = np.array(
            [(src.pose if is_entity else src.entity_pose).__getstate__()  # (x, y, z, qw, qx, qy, qz)
             for src, is_entity in zip(self._cpu_pose_src, self._cpu_pose_is_entity)],
            dtype=np.float32,
        )  # [8, 7]
        body = self._cpu_obj_body
        vel = np.concatenate([body.linear_velocity, body.angular_velocity]).astype(np.float32)
        qq = np.concatenate([art.get_qpos(), art.get_qvel()])[self._cpu_perm2]  # qpos | qvel, REFERENCE order
        force = self._cpu_finger_forces()
        finite = bool(np.isfinite(qq[:17]).all() and np.isfinite(poses[6]).all() and np.abs(qq[17:]).max() < QVEL_GUARD)
        target, target_src = self.agent.numpy_targets()
        rel_obj, rb, vel_base = relative_state_np1(poses, vel)
        init = self.obj_init_pose.numpy()[0]
        lift = poses[6, 2:3] - init[2:3]
        contacts = force > k["contact"]
        success = lift >= k["lift"]
        elapsed = self._elapsed_steps.numpy().copy()
        tips = rel_obj[:5, :3] - self._pregrasp_tips_np
        buf = np.concatenate([  # _CPU_LAYOUT; the first 124: the flat state observation
            qq, target[0], rb[self._HAND_TIPS_OBJ].reshape(49), vel_base, (rb[:5, :3] - rb[6, :3]).reshape(15),
            contacts, lift, elapsed.astype(np.float32) / k["horizon"],
            rel_obj.reshape(42), poses.reshape(56), vel, force, rb.reshape(49), vel_base,
            init, np.sqrt((tips * tips).sum(-1)).sum(keepdims=True),
            success,  # the sparse reward (success - fail; fail is False here)
        ], dtype=np.float32)[None]  # fresh each step: the returned tensors view it
        st = _CpuState(buf=buf, finite=finite)
        if finite:
            fn = torch.from_numpy
            # success, fail, terminated (= success | fail), truncated, contacts[5]: separate views, no aliasing
            flags = np.concatenate([success, k["false"], success, k["false"], contacts])[None]
            ro = buf[:, 124:166].reshape(1, 6, 7)
            st.update(
                obs=fn(buf[:, :124]), target_src=target_src, sparse_reward=fn(buf[:, 296]),
                terminated=fn(flags[:, 2]), truncated=fn(flags[:, 3]),
            )
            st["info"] = dict(
                success=fn(flags[:, 0]), fail=fn(flags[:, 1]), obj_lift=fn(buf[:, 122]), contacts=fn(flags[:, 4:]),
                tip_rel_obj=fn(ro[:, :5]), palm_rel_obj=fn(ro[:, 5]), obj_pose=fn(buf[:, 208:215]),
                obj_init_pose=fn(buf[:, 288:295]), elapsed_steps=fn(elapsed), tip_dist_pregrasp=fn(buf[:, 295]),
            )
        return st

    _HAND_TIPS_OBJ = np.array([5, 0, 1, 2, 3, 4, 6])  # rel_base rows in obs order: hand, 5 tips, object

    def _cpu_finger_forces(self) -> np.ndarray:
        """[5] largest |F| between each finger's L1/L2 links and the object, from one get_contacts()."""
        index, obj_body = self._cpu_link_index, self._cpu_obj_body
        acc = None
        for c in self.scene.px.get_contacts():
            b0, b1 = c.bodies
            if b0 is obj_body:
                i, sign = index.get(b1), -1.0
            elif b1 is obj_body:
                i, sign = index.get(b0), 1.0
            else:
                continue
            if i is None:
                continue
            if acc is None:
                acc = np.zeros((10, 3))
            for pt in c.points:
                acc[i] += sign * pt.impulse
        if acc is None:  # no finger touches the object (most steps)
            return np.zeros(5, np.float32)
        force = np.linalg.norm(acc.astype(np.float32), axis=-1) / np.float32(self.scene.px.timestep)
        return force.reshape(5, 2).max(axis=1)
