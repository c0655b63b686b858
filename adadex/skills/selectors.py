"""Selector interface: (image, instruction, skills, scene) -> Selection(index, name, rationale)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np

from adadex.skills.library import Scene, Skill, SkillError, SkillLibrary, feasible

BACKENDS = ("offline", "vlm", "random")
# Longest instruction any backend accepts (characters): a request to grasp a bottle is a sentence or
# two; 2000 leaves room for a paragraph while keeping a pasted document out of a VLM request.
MAX_INSTRUCTION_CHARS = 2000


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


def check_instruction(instruction: Any, allow_empty: bool = False) -> str:
    """The instruction as a str, or a one-line SelectorError: not text, empty (unless allowed), too long."""
    if instruction is None and allow_empty:
        return ""
    if not isinstance(instruction, str):
        raise SelectorError(f"instruction must be text, got {type(instruction).__name__}")
    if not allow_empty and not instruction.strip():
        raise SelectorError("empty instruction: say what to pick up, e.g. --instruction \"pick up the bottle\"")
    if len(instruction) > MAX_INSTRUCTION_CHARS:
        raise SelectorError(f"instruction has {len(instruction)} characters; at most {MAX_INSTRUCTION_CHARS} "
                            "are accepted")
    return instruction


def skill_list(skills: list[Skill] | SkillLibrary) -> list[Skill]:
    out = list(skills)
    if not out:
        raise SelectorError("no skills to select from")
    return out


class RandomSelector:
    """The paper's baseline: a uniformly random skill, ignoring the image and the instruction (seeded)."""

    name = "random"

    def __init__(self, seed: int = 0, guard: bool = False) -> None:
        if not isinstance(seed, (int, np.integer)) or isinstance(seed, bool) or seed < 0:
            raise SelectorError(f"seed must be an integer >= 0, got {seed!r}")
        self.rng = np.random.default_rng(seed)
        self.guard = guard  # False: the paper's baseline (ignores the scene); True: uniform over feasible skills

    def select(self, image: Any, instruction: str, skills: list[Skill] | SkillLibrary, scene: Any = None) -> Selection:
        sk = skill_list(skills)
        if self.guard:
            sc = Scene.coerce(scene)
            ok = [i for i, _, w in feasible(sk, sc) if w is None]
            if not ok:
                raise SelectorError(f"no skill's preconditions hold for a {sc.orientation} {sc.object or 'object'}")
            i = ok[int(self.rng.integers(len(ok)))]
            return Selection(i, sk[i].name, "Random baseline with the preconditions guard: skill drawn uniformly "
                             "among the feasible ones, instruction ignored.", backend=self.name)
        i = int(self.rng.integers(len(sk)))
        return Selection(i, sk[i].name, "Random baseline: skill drawn uniformly, image and instruction ignored.",
                         backend=self.name)
