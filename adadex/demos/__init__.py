"""Human demonstrations: one dataclass for DexYCB sequences and the synthetic generator."""

from __future__ import annotations

from pathlib import Path

from adadex.demos.human_demo import DemoError, HumanDemo

DATA_DIR = Path(__file__).resolve().parent.parent / "data" / "demos"
# The 11 shipped demos: the 8 envs and the 3 bleach skills of the selection experiment.
DEMO_NAMES: tuple[str, ...] = (
    "mustard_pose1", "mustard_pose2",
    "bleach_pose1", "bleach_pose2",
    "cracker_pose1", "cracker_pose2",
    "sugar_pose1", "sugar_pose2",
    "bleach_bottom", "bleach_upper_middle", "bleach_lying",
)


def demo_path(name: str) -> Path:
    return DATA_DIR / f"{name}.npz"


def load_demo(name_or_path: str | Path) -> HumanDemo:
    """A shipped demo by name, or any demo npz by path."""
    key = str(name_or_path)
    if key in DEMO_NAMES:
        path = demo_path(key)
        if not path.exists():
            raise DemoError(f"shipped demo {key!r} is missing ({path}); run: python -m adadex.demos generate")
        return HumanDemo.load(path)
    path = Path(name_or_path)
    if path.suffix == ".npz" or path.exists():
        return HumanDemo.load(path)
    raise DemoError(f"unknown demo {key!r}: not a shipped name ({', '.join(DEMO_NAMES)}) nor an existing .npz file")


__all__ = ["HumanDemo", "DemoError", "DEMO_NAMES", "DATA_DIR", "demo_path", "load_demo"]
