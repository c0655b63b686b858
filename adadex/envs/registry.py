"""The 11 AdaDex tasks (an object + the reference of the same name), and the reference's frame schedule.

Kept apart from `make_env` (adadex.envs.tasks) so the env class can use them without importing its own factory.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from adadex.envs.spec import CONTROL_FREQ
from adadex.objects import OBJECTS

ENV_TASKS: tuple[str, ...] = tuple(f"{o}_pose{k}" for o in ("mustard", "bleach", "cracker", "sugar") for k in (1, 2))
SKILL_TASKS: tuple[str, ...] = ("bleach_bottom", "bleach_upper_middle", "bleach_lying")
TASKS: tuple[str, ...] = ENV_TASKS + SKILL_TASKS


def task_object(task: str) -> str:
    """Object name of a task; one-line ValueError for an unknown task."""
    if task not in TASKS:
        raise ValueError(f"unknown task {task!r}; known tasks: {', '.join(TASKS)}")
    return task.split("_", 1)[0]


def resolve_task(task: str, reference=None):
    """(object name, RobotReference). `reference` may be a RobotReference, a path, or None (shipped one)."""
    obj = task_object(task)
    from adadex.retarget.reference import RobotReference

    if reference is None:
        try:
            from adadex.retarget import load_reference
        except ImportError as e:  # the retarget package predates load_reference
            raise RuntimeError(f"cannot load the reference of task {task!r}: {e}") from None
        reference = load_reference(task)
    elif isinstance(reference, (str, Path)):
        reference = RobotReference.load(reference)
    if not isinstance(reference, RobotReference):
        raise TypeError(f"reference must be a RobotReference or a path, got {type(reference).__name__}")
    if reference.object_id not in (obj, OBJECTS[obj].ycb_folder):
        raise ValueError(f"task {task!r} needs a {obj} reference, got object_id {reference.object_id!r} ({reference.name!r})")
    return obj, reference


def reference_schedule(reference, horizon: int, hold: int = 10, control_freq: int = CONTROL_FREQ) -> np.ndarray:
    """Reference frame index per control step t: the frame the robot should have reached when step t ends.

    References built with a real-time timing (provenance ``"schedule": "realtime"``, adadex.retarget.build)
    are played at their own frame rate: step t ends at time (t + 1) / control_freq, i.e. frame
    round((t + 1) * fps / control_freq), held at the last frame. Older references (no such key) keep the
    schedule their results were produced with: the whole reference spread over horizon - hold steps, then held.
    """
    t = np.arange(horizon)
    last = reference.num_frames - 1
    prov = getattr(reference, "provenance", None) or {}
    if prov.get("schedule") == "realtime":
        return np.clip(np.round((t + 1) * float(reference.fps) / control_freq), 0, last).astype(int)
    span = max(horizon - hold - 1, 1)
    return np.clip(np.round(t / span * last), 0, last).astype(int)


