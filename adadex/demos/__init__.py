"""Human demonstrations: one dataclass for DexYCB sequences and the synthetic generator."""

from adadex.demos.human_demo import HumanDemo, DemoError

__all__ = ["HumanDemo", "DemoError"]
