"""Optional heavy dependencies (Pinocchio, NLopt): the real module when it is installed, else a
stand-in that raises one clear line on first use.

Why: only building a robot reference needs them. Loading a cached reference, the envs and PPO do
not, so a machine that has only the simulation stack (a bare CUDA image plus the wheels of
scripts/gpu_wheels.sh) can still run the shipped tasks.
"""

from __future__ import annotations

import importlib
from types import ModuleType
from typing import Any


class MissingModule:
    """Stands in for a module that is not installed; any attribute access raises ModuleNotFoundError."""

    def __init__(self, name: str, needed_for: str, pip_name: str) -> None:
        self._name, self._needed_for, self._pip_name = name, needed_for, pip_name

    def __getattr__(self, attr: str) -> Any:
        if attr.startswith("__"):
            raise AttributeError(attr)
        raise ModuleNotFoundError(
            f"{self._name} is not installed; it is needed for {self._needed_for} (pip install {self._pip_name})",
            name=self._name,
        )

    def __bool__(self) -> bool:
        return False


def optional_import(name: str, needed_for: str, pip_name: str | None = None) -> ModuleType | MissingModule:
    """`importlib.import_module(name)`, or a MissingModule when `name` itself is absent (a missing
    dependency inside an installed package still raises, so a broken install is not hidden)."""
    try:
        return importlib.import_module(name)
    except ModuleNotFoundError as e:
        if e.name != name:
            raise
        return MissingModule(name, needed_for, pip_name or name)
