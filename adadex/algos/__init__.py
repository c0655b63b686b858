"""The algorithms a run can train with (`algo.name`): each module here registers its runner with `@register`.

A runner gets a `Job` (the composed config, the run folder, the base metrics keys, the step plan) and returns an
`Outcome` (its metrics, curve rows, an optional trace and artifacts); `adadex.train.train` does everything around
it (the config check, seeding, the result folder, provenance, atomic writes, the failure record). The options of
Hydra's `algo` group (conf/algo/<name>.yaml, `name: <name>`) are the names a config can choose; a test checks that
every option has a runner here and every runner an option. A new algorithm is a module here whose runner
registers itself, named in SHIPPED.

- `ppo` (adadex.algos.ppo): the paper's method and its variants, PPO on the grasp MDP;
- `edit_search` (adadex.algos.edit_search): beyond the paper, a CEM over one edit of the reference;
- `edit_policy` (adadex.algos.edit_policy): beyond the paper, a pose-conditioned policy over that edit.
"""


from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from omegaconf import DictConfig

from adadex.config import ConfigError
from adadex.run_config import StepPlan


@dataclass
class Job:
    """What every algorithm gets. `base` holds the metrics keys every run records; an algorithm may add
    its own (PPO: the pretrain steps of a searched reference edit), which a failure record then keeps."""

    cfg: DictConfig
    run_dir: Path
    base: dict[str, Any]
    device: str
    sim_backend: str
    num_envs: int
    plan: StepPlan  # PPO's step plan (edit_search counts its own steps against budget.total_steps)


@dataclass
class Outcome:
    """An algorithm's result: its metrics keys (after the base ones in metrics.json), curve rows,
    an optional episode trace, and the tail of the one-line progress report."""

    metrics: dict[str, Any]
    curve: list[dict[str, Any]]
    trace: list[dict[str, Any]] | None
    summary: str
    artifacts: dict[str, Any] = field(default_factory=dict)  # file name -> object with save(path), beside metrics.json


Runner = Callable[[Job], Outcome]
ALGORITHMS: dict[str, Runner] = {}


def register(name: str) -> Callable[[Runner], Runner]:
    """Decorator: `fn` is the runner of algo.name `name` (one per name)."""

    def add(fn: Runner) -> Runner:
        if fn.__module__ == "__main__":  # `python -m adadex.algos.<module>`: the imported copy registers
            return fn
        if name in ALGORITHMS and ALGORITHMS[name] is not fn:
            raise ValueError(f"algorithm {name!r} is registered twice ({ALGORITHMS[name].__module__}, {fn.__module__})")
        ALGORITHMS[name] = fn
        return fn

    return add


# The modules of the shipped algorithms: imported on the first lookup, which registers their runners (imported
# by name, so `python -m adadex.algos.<module>` does not find itself imported by the package first).
SHIPPED = ("adadex.algos.ppo", "adadex.algos.edit_search", "adadex.algos.edit_policy")


def algorithms() -> dict[str, Runner]:
    """Every registered runner by name (the shipped ones imported first)."""
    import importlib

    for module in SHIPPED:
        importlib.import_module(module)
    return ALGORITHMS


def algorithm(name: str) -> Runner:
    """The runner of algo.name `name`; an unknown name is a one-line ConfigError."""
    known = algorithms()
    try:
        return known[str(name)]
    except KeyError:
        raise ConfigError(f"unknown algo.name {name!r}; known: {', '.join(known)}") from None

