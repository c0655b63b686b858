"""Object builders: ManiSkill's YCB meshes when present, else primitive stand-ins (adadex.objects sizes/masses).

Object frame (both paths, a project convention): origin at the centre of the object's standing
bounding box (adadex.objects extents), z up along the standing axis, so an upright object rests at
z = extents[2] / 2. The stand-ins are convex compounds:

* boxes (cracker, sugar): one cuboid of the full extents;
* bottles (mustard, bleach): body cuboid + shoulder cuboid + cap cylinder; bleach also has a handle
  on its +y side, so the whole compound fills the YCB extents.

Mass is set to the YCB weight exactly (density = mass / compound volume).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import sapien
import torch
from mani_skill import ASSET_DIR

from adadex.objects import ObjectSpec, Part, get_object_spec, primitive_parts  # noqa: F401  (re-exported)

# Project choice: object surface friction (PhysX averages it with the other body's: with the
# finger pads 2.0/1.5 -> 1.4/1.05; with the table's default 0.3 -> 0.55/0.45).
OBJECT_STATIC_FRICTION = 0.8
OBJECT_DYNAMIC_FRICTION = 0.6

COLORS = {"cracker": (0.75, 0.2, 0.15, 1), "sugar": (0.9, 0.85, 0.6, 1), "mustard": (0.95, 0.8, 0.1, 1), "bleach": (0.9, 0.9, 0.95, 1)}


def ycb_model_dir(spec: ObjectSpec) -> Path:
    return Path(ASSET_DIR) / "assets" / "mani_skill2_ycb" / "models" / spec.ycb_folder


def ycb_available(spec: ObjectSpec) -> bool:
    info = Path(ASSET_DIR) / "assets" / "mani_skill2_ycb" / "info_pick_v0.json"
    return info.exists() and (ycb_model_dir(spec) / "collision.ply").exists()


class GraspObject:
    """Builds one object actor per sub-scene and knows its rest height for any orientation."""

    def __init__(self, name: str, use_ycb: bool | None = None):
        self.spec = get_object_spec(name)
        self.use_ycb = ycb_available(self.spec) if use_ycb is None else use_ycb
        self.parts = primitive_parts(self.spec)
        if self.use_ycb:
            self._hull_points = self._ycb_bbox_points()
        else:
            self._hull_points = np.concatenate([p.points() for p in self.parts])

    @property
    def source(self) -> str:
        return "ycb_mesh" if self.use_ycb else "primitive_standin"

    def _ycb_bbox_points(self) -> np.ndarray:
        import json

        info = json.loads((Path(ASSET_DIR) / "assets" / "mani_skill2_ycb" / "info_pick_v0.json").read_text())
        meta = info[self.spec.ycb_folder]
        scale = meta.get("scales", [1.0])[0]
        lo, hi = np.array(meta["bbox"]["min"]) * scale, np.array(meta["bbox"]["max"]) * scale
        return np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])

    def rest_z(self, quat_wxyz: torch.Tensor) -> torch.Tensor:
        """[B, 4] orientations -> [B] z of the object origin so that its lowest point touches z = 0."""
        from mani_skill.utils.geometry.rotation_conversions import quaternion_apply

        pts = torch.as_tensor(self._hull_points, dtype=torch.float32, device=quat_wxyz.device)  # [N, 3]
        q = quat_wxyz[:, None, :].expand(-1, pts.shape[0], -1)
        world = quaternion_apply(q, pts[None].expand(quat_wxyz.shape[0], -1, -1))
        return -world[..., 2].min(dim=1).values

    def build(self, scene, name: str = "object", add_visual: bool = True):
        builder = scene.create_actor_builder()
        mat = sapien.physx.PhysxMaterial(OBJECT_STATIC_FRICTION, OBJECT_DYNAMIC_FRICTION, 0.0)
        color = COLORS.get(self.spec.name, (0.7, 0.7, 0.7, 1))
        if self.use_ycb:
            import json

            info = json.loads((Path(ASSET_DIR) / "assets" / "mani_skill2_ycb" / "info_pick_v0.json").read_text())
            scale = info[self.spec.ycb_folder].get("scales", [1.0])[0]
            d = ycb_model_dir(self.spec)
            builder.add_multiple_convex_collisions_from_file(str(d / "collision.ply"), scale=[scale] * 3, material=mat, density=1000)
            if add_visual:
                builder.add_visual_from_file(str(d / "textured.obj"), scale=[scale] * 3)
        else:
            density = self.spec.mass / sum(p.volume() for p in self.parts)
            for p in self.parts:
                if p.kind == "box":
                    builder.add_box_collision(pose=sapien.Pose(p=p.center), half_size=p.size, material=mat, density=density)
                    if add_visual:
                        builder.add_box_visual(pose=sapien.Pose(p=p.center), half_size=p.size, material=sapien.render.RenderMaterial(base_color=color))
                else:
                    # SAPIEN cylinders lie along x: rotate +90 deg about y to stand along z.
                    pose = sapien.Pose(p=p.center, q=[np.cos(np.pi / 4), 0, np.sin(np.pi / 4), 0])
                    builder.add_cylinder_collision(pose=pose, radius=p.size[0], half_length=p.size[1], material=mat, density=density)
                    if add_visual:
                        builder.add_cylinder_visual(pose=pose, radius=p.size[0], half_length=p.size[1], material=sapien.render.RenderMaterial(base_color=color))
        builder.initial_pose = sapien.Pose(p=[0, 0, self.spec.extents[2] / 2 + 0.01])
        actor = builder.build(name=name)
        # The real weight exactly, whatever volume PhysX computed (its cylinders are convex meshes).
        for body in actor._bodies:
            if abs(body.mass - self.spec.mass) > 1e-6:
                ratio = self.spec.mass / body.mass
                body.mass = self.spec.mass
                body.inertia = np.asarray(body.inertia) * ratio
        return actor
