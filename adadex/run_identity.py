"""A run's identity: the config hash that names its run folder and keys its checkpoint, the training code's
version, and the Hydra resolvers that place a run's results (results/ for a declared table sweep, else
outputs/results) and find another sweep's artifacts."""

from __future__ import annotations

import functools
import hashlib
import json
import re
from pathlib import Path

from omegaconf import DictConfig, OmegaConf

CONF_DIR = Path(__file__).resolve().parents[1] / "conf"
# Names that become path components of results_dir / runs_dir: a plain name, never a path.
NAME_RE = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.+-]*")


# Keys that do not change what is trained / measured (paths, resume policy, logging, test hooks).
_HASH_EXCLUDE = ("results_dir", "runs_dir", "run_dir", "resume", "logger", "fail_at_step", "sweep_name", "allow_dirty",
                 "overwrite")


def _hashed_container(cfg: DictConfig) -> dict:
    """The resolved config minus the keys above. `hydra` and `run_dir` are dropped *before* resolving,
    so the run-dir resolver below can call this on the config it is part of without recursion."""
    d = OmegaConf.to_container(cfg, resolve=False)
    assert isinstance(d, dict)
    d.pop("hydra", None)
    d.pop("run_dir", None)
    d = OmegaConf.to_container(OmegaConf.create(d), resolve=True)
    assert isinstance(d, dict)
    return {k: v for k, v in d.items() if k not in _HASH_EXCLUDE}


def container_hash(d: dict) -> str:
    """The config hash of a hashed container (_hashed_container)."""
    return hashlib.sha256(json.dumps(d, sort_keys=True, default=str).encode()).hexdigest()[:16]


def config_hash(cfg: DictConfig) -> str:
    return container_hash(_hashed_container(cfg))


# The training code's version, recorded in every run's metrics.json as "training_version": bump it when a change
# alters what a run learns or how it is tested without changing its config (its config hash): the env's physics or
# reward code, the PPO update, the test protocol. `make matrix` (adadex.matrix) reruns the results of an older one;
# results without the key are version 0. From version 2 on it is part of the run folder's name too, so a checkpoint
# of an older version is not resumed by newer code. Project choice (the paper has no such stamp).
TRAINING_VERSION = 1


def run_key(cfg: DictConfig, hash_: str | None = None) -> str:
    """Last path part of the default run_dir: `<budget.name>-<first 12 hex digits of config_hash>`, plus `-t<N>`
    from TRAINING_VERSION 2 on (`hash_`: the config hash of `cfg` when the caller has it)."""
    name = str(OmegaConf.select(cfg, "budget.name", default="budget"))
    name = name if NAME_RE.fullmatch(name) and ".." not in name else "budget"
    version = f"-t{TRAINING_VERSION}" if TRAINING_VERSION > 1 else ""
    return f"{name}-{(hash_ or config_hash(cfg))[:12]}{version}"


def _run_key_resolver(*, _root_: DictConfig) -> str:
    return run_key(_root_)


if not OmegaConf.has_resolver("adadex_run_key"):
    OmegaConf.register_new_resolver("adadex_run_key", _run_key_resolver)

TABLES_RESULTS_DIR, TRIAL_RESULTS_DIR = "results", "outputs/results"


@functools.lru_cache(maxsize=1)
def table_sweeps() -> frozenset[str]:
    """The sweep_name of every declared table sweep (a `sweep_name:` line in conf/sweep/*.yaml)."""
    names = set()
    for p in (CONF_DIR / "sweep").glob("*.yaml"):
        for line in p.read_text().splitlines():
            m = re.match(r"^sweep_name:\s*([A-Za-z0-9_.-]+)\s*(#.*)?$", line)
            if m:
                names.add(m[1])
    return frozenset(names)


def default_results_dir(sweep_name: str) -> str:
    """results/ for a declared table sweep, outputs/results (git-ignored) for a single run or an ad-hoc sweep."""
    return TABLES_RESULTS_DIR if str(sweep_name) in table_sweeps() else TRIAL_RESULTS_DIR


def _results_dir_resolver(*, _root_: DictConfig) -> str:
    return default_results_dir(str(OmegaConf.select(_root_, "sweep_name", default="single")))


if not OmegaConf.has_resolver("adadex_results_dir"):
    OmegaConf.register_new_resolver("adadex_results_dir", _results_dir_resolver)


def _artifacts_dir_resolver(sweep: str, *, _root_: DictConfig) -> str:
    """Where a preset finds another sweep's artifact (an edited reference, an edit rule): that sweep's
    results folder, unless this run names its own results_dir (then there, as before)."""
    own = str(OmegaConf.select(_root_, "results_dir", default=TRIAL_RESULTS_DIR))
    return default_results_dir(str(sweep)) if own == TRIAL_RESULTS_DIR else own


if not OmegaConf.has_resolver("adadex_artifacts_dir"):
    OmegaConf.register_new_resolver("adadex_artifacts_dir", _artifacts_dir_resolver)
