"""Atomic checkpoints: model, optimiser, normaliser, step counters, curriculum, RNG states."""

from __future__ import annotations

import random
import shutil
from pathlib import Path
from typing import Any

import numpy as np
import torch

from adadex.io import atomic_path

CKPT_NAME = "checkpoint.pt"


def rng_state() -> dict[str, Any]:
    state = {"torch": torch.get_rng_state(), "numpy": np.random.get_state(), "python": random.getstate()}
    if torch.cuda.is_available():
        state["cuda"] = torch.cuda.get_rng_state_all()
    return state


def set_rng_state(state: dict[str, Any]) -> None:
    torch.set_rng_state(state["torch"])
    np.random.set_state(state["numpy"])
    random.setstate(state["python"])
    if "cuda" in state and torch.cuda.is_available():
        torch.cuda.set_rng_state_all(state["cuda"])


class CheckpointWriteError(OSError):
    """A checkpoint that could not be written (full disk, unwritable folder): names the file and the fix."""


def save_checkpoint(path: str | Path, state: dict[str, Any]) -> None:
    """Write `state` (plus RNG states) so that a crash never leaves a half-written checkpoint. A failed
    write (torch's zip writer says only "enforce fail at inline_container.cc") keeps the previous checkpoint
    and raises CheckpointWriteError naming the file, the free space and what to do."""
    path = Path(path)
    state = dict(state, rng=rng_state())
    try:
        with atomic_path(path, suffix=".tmp") as tmp:
            torch.save(state, tmp)
    except (RuntimeError, OSError) as e:
        try:
            free = f"{shutil.disk_usage(path.parent).free / 2**20:.0f} MiB free on its disk"
        except OSError:
            free = "its folder is not readable"
        detail = str(e).strip().splitlines()[0] if str(e).strip() else type(e).__name__
        raise CheckpointWriteError(f"could not write checkpoint {path} ({free}; {detail}): free space or fix the "
                                   "folder's permissions, then rerun the same command: it resumes from the last "
                                   "checkpoint written") from None


def load_checkpoint(path: str | Path, map_location: str | torch.device = "cpu") -> dict[str, Any]:
    return torch.load(path, map_location=map_location, weights_only=False)
