"""Selector interface: (image, instruction, skills, scene) -> Selection(index, name, rationale)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np

from adadex.skills.library import Skill, SkillError, SkillLibrary

BACKENDS = ("offline", "vlm", "random")


class SelectorError(SkillError):
    """A selector could not decide (no key, no server, unparsable replies); one line."""


@dataclass(frozen=True)
class Selection:
    index: int  # 0-based position in the skill list (the VLM sees 1-based numbers)
    name: str
    rationale: str
    backend: str = ""
    details: dict[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        return {"skill": self.name, "index": self.index, "number": self.index + 1, "rationale": self.rationale,
                "backend": self.backend, **({"details": self.details} if self.details else {})}


class Selector(Protocol):
    name: str

    def select(self, image: Any, instruction: str, skills: list[Skill] | SkillLibrary, scene: Any = None) -> Selection:
        ...


def skill_list(skills: list[Skill] | SkillLibrary) -> list[Skill]:
    out = list(skills)
    if not out:
        raise SelectorError("no skills to select from")
    return out


class RandomSelector:
    """The paper's baseline: a uniformly random skill, ignoring the image and the instruction (seeded)."""

    name = "random"

    def __init__(self, seed: int = 0) -> None:
        self.rng = np.random.default_rng(seed)

    def select(self, image: Any, instruction: str, skills: list[Skill] | SkillLibrary, scene: Any = None) -> Selection:
        sk = skill_list(skills)
        i = int(self.rng.integers(len(sk)))
        return Selection(i, sk[i].name, "Random baseline: skill drawn uniformly, image and instruction ignored.",
                         backend=self.name)


def make_selector(backend: str = "offline", seed: int = 0, **cfg: Any) -> Selector:
    """Build a selector by backend name; cfg goes to the backend (vlm: base_url, model, api_key, ...)."""
    if backend == "offline":
        from adadex.skills.offline import OfflineSelector

        return OfflineSelector(**cfg)
    if backend == "random":
        return RandomSelector(seed=seed)
    if backend == "vlm":
        from adadex.skills.vlm import VLMConfig, VLMSelector

        return VLMSelector(VLMConfig.from_env(**cfg))
    raise SelectorError(f"unknown selector backend {backend!r}; known: {list(BACKENDS)}")
