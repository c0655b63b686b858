"""The four YCB objects of the paper: sizes and masses shared by the demo generator and the env builders."""

from __future__ import annotations

from dataclasses import dataclass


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


def get_object_spec(name: str) -> ObjectSpec:
    try:
        return OBJECTS[name]
    except KeyError:
        raise ValueError(f"unknown object {name!r}; known: {sorted(OBJECTS)}") from None
