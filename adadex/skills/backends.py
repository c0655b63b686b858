"""Selector backends by name: the one place that knows all of them (offline, VLM, random)."""

from __future__ import annotations

from typing import Any

from adadex.skills.offline import OfflineSelector
from adadex.skills.selectors import BACKENDS, RandomSelector, Selector, SelectorError
from adadex.skills.vlm import VLMConfig, VLMSelector

__all__ = ["BACKENDS", "make_selector"]


def make_selector(backend: str = "offline", seed: int = 0, guard: bool | None = None, **cfg: Any) -> Selector:
    """Build a selector by backend name; cfg goes to the backend (vlm: base_url, model, api_key, ...).

    guard: the preconditions guard. The offline selector always has it (it decides among feasible
    skills only); the VLM has it unless guard=False; the random baseline only with guard=True (by
    default it is the paper's baseline, which ignores the scene)."""
    if backend == "offline":
        if guard is False:
            raise SelectorError("the offline selector always applies the preconditions guard")
        return OfflineSelector(**cfg)
    if backend == "random":
        return RandomSelector(seed=seed, guard=bool(guard))
    if backend == "vlm":
        return VLMSelector(VLMConfig.from_env(**cfg), guard=guard is not False)
    raise SelectorError(f"unknown selector backend {backend!r}; known: {list(BACKENDS)}")
