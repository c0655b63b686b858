"""Selector interface: (image, instruction, skills, scene) -> Selection(index, name, rationale)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np

from adadex.skills.library import Skill, SkillError, SkillLibrary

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


def guard_selection(sel: Selection, skills: list[Skill], scene: Any, instruction: str) -> Selection:
    """The preconditions guard for any backend: a choice whose preconditions fail for the scene's known
    orientation / object is replaced by the offline selector's choice among the feasible skills.
    Unknown orientation (no state, no pose, no --scene): nothing to check, the choice stands."""
    from adadex.skills.library import Scene, feasible

    sc = Scene.coerce(scene)
    if sc.orientation is None and sc.object is None:
        return sel
    why = dict((s.name, w) for _, s, w in feasible(skills, sc)).get(sel.name)
    if why is None:
        return sel
    if sc.orientation is None:
        raise SelectorError(f"{sel.backend or 'selector'} chose {sel.name}, which {why}")
    from adadex.skills.offline import OfflineSelector

    alt = OfflineSelector().select(None, instruction, skills, scene=sc)
    rationale = (f"Guard: the {sel.backend or 'selector'} chose skill {sel.index + 1} ({sel.name}), which {why}, "
                 f"so the preconditions guard replaced it. " + alt.rationale)
    details = dict(sel.details)
    details["guard"] = {"overridden": sel.name, "reason": why, "backend_rationale": sel.rationale,
                        "replaced_by": alt.name}
    details["offline"] = alt.details
    return Selection(alt.index, alt.name, rationale, backend=sel.backend, details=details)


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
            from adadex.skills.library import Scene, feasible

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


def make_selector(backend: str = "offline", seed: int = 0, guard: bool | None = None, **cfg: Any) -> Selector:
    """Build a selector by backend name; cfg goes to the backend (vlm: base_url, model, api_key, ...).

    guard: the preconditions guard. The offline selector always has it (it decides among feasible
    skills only); the VLM has it unless guard=False; the random baseline only with guard=True (by
    default it is the paper's baseline, which ignores the scene)."""
    if backend == "offline":
        from adadex.skills.offline import OfflineSelector

        if guard is False:
            raise SelectorError("the offline selector always applies the preconditions guard")
        return OfflineSelector(**cfg)
    if backend == "random":
        return RandomSelector(seed=seed, guard=bool(guard))
    if backend == "vlm":
        from adadex.skills.vlm import VLMConfig, VLMSelector

        return VLMSelector(VLMConfig.from_env(**cfg), guard=guard is not False)
    raise SelectorError(f"unknown selector backend {backend!r}; known: {list(BACKENDS)}")
