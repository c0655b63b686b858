"""Skill library, language-grounded skill selection (offline / VLM / random) and the selection protocol."""

from adadex.skills.backends import BACKENDS, make_selector
from adadex.skills.library import (
    DEFAULT_MANIFEST,
    Policy,
    Preconditions,
    Scene,
    Skill,
    SkillError,
    SkillLibrary,
    load_skill_policy,
    orientation_from_pose,
)
from adadex.skills.selectors import RandomSelector, Selection, Selector, SelectorError

__all__ = [
    "BACKENDS",
    "DEFAULT_MANIFEST",
    "Policy",
    "Preconditions",
    "RandomSelector",
    "Scene",
    "Selection",
    "Selector",
    "SelectorError",
    "Skill",
    "SkillError",
    "SkillLibrary",
    "load_skill_policy",
    "make_selector",
    "orientation_from_pose",
]
