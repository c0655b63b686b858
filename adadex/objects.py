"""The four YCB objects of the paper: sizes and masses shared by the demo generator and the env builders."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class ObjectSpec:
    name: str  # project name: mustard, bleach, cracker, sugar
    dexycb_id: int  # index in DexYCB's ycb_ids list (1-based)
    ycb_folder: str  # ManiSkill's mani_skill2_ycb model folder
    extents: tuple[float, float, float]  # full size x, y, z in metres (standing, in the object frame)
    mass: float  # kg
    shape: str  # "box" or "bottle"


# Sizes: YCB dataset dimensions (rounded to mm); masses: YCB's published weights.
OBJECTS: dict[str, ObjectSpec] = {
    "cracker": ObjectSpec("cracker", 2, "003_cracker_box", (0.060, 0.158, 0.210), 0.411, "box"),
    "sugar": ObjectSpec("sugar", 3, "004_sugar_box", (0.038, 0.089, 0.175), 0.514, "box"),
    "mustard": ObjectSpec("mustard", 5, "006_mustard_bottle", (0.058, 0.095, 0.190), 0.603, "bottle"),
    "bleach": ObjectSpec("bleach", 12, "021_bleach_cleanser", (0.065, 0.098, 0.250), 1.131, "bottle"),
}
DEXYCB_ID_TO_NAME = {spec.dexycb_id: name for name, spec in OBJECTS.items()}


def object_spec_for(object_id: str) -> ObjectSpec | None:
    """The spec of a demo's / reference's object_id (project name or ManiSkill YCB folder); None if unknown."""
    return OBJECTS.get(object_id) or next((o for o in OBJECTS.values() if o.ycb_folder == object_id), None)


def get_object_spec(name: str) -> ObjectSpec:
    try:
        return OBJECTS[name]
    except KeyError:
        raise ValueError(f"unknown object {name!r}; known: {sorted(OBJECTS)}") from None


def _box_sdf(p: np.ndarray, center, half) -> np.ndarray:
    q = np.abs(p - np.asarray(center)) - np.asarray(half)
    return np.linalg.norm(np.maximum(q, 0.0), axis=-1) + np.minimum(np.max(q, axis=-1), 0.0)


def _cylinder_sdf(p: np.ndarray, center, radius: float, half_length: float) -> np.ndarray:
    d = p - np.asarray(center)
    w = np.stack([np.linalg.norm(d[..., :2], axis=-1) - radius, np.abs(d[..., 2]) - half_length], axis=-1)
    return np.linalg.norm(np.maximum(w, 0.0), axis=-1) + np.minimum(np.max(w, axis=-1), 0.0)


def object_sdf(spec: ObjectSpec, p_obj: np.ndarray) -> np.ndarray:
    """Signed distance (m) of points [..., 3] in the object frame to the surface of the object's stand-in:
    the union of its primitive_parts, the very shapes the simulator collides with (the cap cylinder
    exactly, where the simulator uses its circumscribed 16-gon). Exact outside, a lower bound inside."""
    p = np.asarray(p_obj, dtype=np.float64)
    out = None
    for part in primitive_parts(spec):
        if part.kind == "box":
            d = _box_sdf(p, part.center, part.size)
        else:
            d = _cylinder_sdf(p, part.center, part.size[0], part.size[1])
        out = d if out is None else np.minimum(out, d)
    return out


def world_sdf(spec: ObjectSpec, obj_rot: np.ndarray, obj_pos: np.ndarray, p_world: np.ndarray) -> np.ndarray:
    """object_sdf of world points [..., 3] for an object at (rotation [3, 3], position [3])."""
    return object_sdf(spec, (np.asarray(p_world) - obj_pos) @ obj_rot)


def surface_normal(spec: ObjectSpec, obj_rot: np.ndarray, obj_pos: np.ndarray, p_world: np.ndarray,
                   h: float = 1e-4) -> np.ndarray:
    """Outward unit normal (world) of the stand-in surface nearest to a world point [3] (SDF gradient)."""
    p = np.asarray(p_world, dtype=np.float64)
    g = np.array([(world_sdf(spec, obj_rot, obj_pos, p + h * e) - world_sdf(spec, obj_rot, obj_pos, p - h * e)) / (2 * h)
                  for e in np.eye(3)])
    n = float(np.linalg.norm(g))
    return g / n if n > 1e-9 else np.zeros(3)


@dataclass(frozen=True)
class Part:
    kind: str  # "box" | "cylinder" (cylinder axis = object z)
    center: tuple[float, float, float]
    size: tuple[float, float, float]  # box: half sizes; cylinder: (radius, half_length, 0)

    def volume(self) -> float:
        if self.kind == "box":
            return 8.0 * self.size[0] * self.size[1] * self.size[2]
        return np.pi * self.size[0] ** 2 * 2.0 * self.size[1]

    def points(self) -> np.ndarray:
        """Points whose convex hull is (or circumscribes, for the cylinder: 16-gon) the part."""
        c = np.asarray(self.center)
        if self.kind == "box":
            s = np.asarray(self.size)
            corners = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], dtype=np.float64)
            return c + corners * s
        r, h = self.size[0], self.size[1]
        a = np.linspace(0, 2 * np.pi, 16, endpoint=False)
        ring = np.stack([r * np.cos(a), r * np.sin(a), np.zeros_like(a)], -1)
        return np.concatenate([c + ring + [0, 0, -h], c + ring + [0, 0, h]])


def primitive_parts(spec: ObjectSpec) -> list[Part]:
    ex, ey, ez = spec.extents
    hz = ez / 2
    if spec.shape == "box":
        return [Part("box", (0, 0, 0), (ex / 2, ey / 2, hz))]
    if spec.name == "mustard":
        body_top = hz - 0.045
        sh_top = hz - 0.022
        return [
            Part("box", (0, 0, (-hz + body_top) / 2), (ex / 2, ey / 2, (body_top + hz) / 2)),
            Part("box", (0, 0, (body_top + sh_top) / 2), (ex * 0.35, ey * 0.3, (sh_top - body_top) / 2)),
            Part("cylinder", (0, 0, (sh_top + hz) / 2), (0.012, (hz - sh_top) / 2, 0)),
        ]
    if spec.name == "bleach":
        handle_y = 0.018  # handle thickness along y, on the +y side
        body_y = ey - handle_y
        yc = -handle_y / 2
        body_top = hz - 0.07
        sh_top = hz - 0.035
        return [
            Part("box", (0, yc, (-hz + body_top) / 2), (ex / 2, body_y / 2, (body_top + hz) / 2)),
            Part("box", (0, yc - 0.01, (body_top + sh_top) / 2), (ex * 0.4, body_y * 0.3, (sh_top - body_top) / 2)),
            Part("cylinder", (0, yc - 0.01, (sh_top + hz) / 2), (0.016, (hz - sh_top) / 2, 0)),
            Part("box", (0, ey / 2 - handle_y / 2, body_top - 0.05), (0.0125, handle_y / 2, 0.05)),
        ]
    return [Part("box", (0, 0, 0), (ex / 2, ey / 2, hz))]
