"""What run.py checks before Hydra composes and once it has: command-line overrides Hydra would accept silently,
values that do not resolve, unwritable folders, a SLURM launcher off a cluster, a dirty tree; and the Hydra
callback (conf/config.yaml) that runs those checks on the composed config and records that composition passed."""

from __future__ import annotations

import hashlib
import os
import re
from pathlib import Path
from typing import Any

from omegaconf import DictConfig, ListConfig, OmegaConf

from adadex.config import ConfigError
from adadex.run_config import validate
from adadex.run_identity import CONF_DIR

# ------------------------------------------------------------------------------------ command line

# Keys that only place a run (its result and run folders already name them): never a result variant.
PATH_KEYS = ("exp", "exp_name", "env", "seed", "sweep", "sweep_name", "results_dir", "runs_dir", "run_dir")
# run.py sets it for a multirun (in its environment and as hydra.job.env_set, which every launcher
# applies inside the job): the keys swept on the command line, space-separated.
SWEPT_KEYS_ENV = "ADADEX_SWEPT_KEYS"


def config_groups() -> dict[str, list[str]]:
    """The suite's config groups (folders of conf/) and their options."""
    if not CONF_DIR.is_dir():
        return {}
    return {d.name: sorted(p.stem for p in d.glob("*.yaml")) for d in sorted(CONF_DIR.iterdir())
            if d.is_dir() and d.name != "hydra"}


def parse_overrides(overrides: list[str]) -> list:
    """Hydra's own parser; a syntax error becomes ConfigError (one line)."""
    from hydra.core.override_parser.overrides_parser import OverridesParser
    from hydra.errors import OverrideParseException

    try:
        return OverridesParser.create().parse_overrides(list(overrides))
    except OverrideParseException as e:
        first = str(e).strip().splitlines()[0] if str(e).strip() else "cannot parse"
        raise ConfigError(f"bad override: {first}") from None


def check_overrides(overrides: list[str], multirun: bool = False) -> None:
    """Refuse overrides that Hydra would accept silently or report with a traceback:
    `~key` / `~group` (the run would fall back to the schema defaults: a silent change of meaning),
    a group given a non-name (`budget=-1`, `env=null`), and launcher choices outside -m."""
    groups = config_groups()
    for o in parse_overrides(overrides):
        key = o.key_or_group
        if o.is_delete():
            hint = f"; choose another option ({', '.join(groups[key])})" if key in groups else ""
            raise ConfigError(f"'{o.input_line}': deleting a config group or key with ~ is not supported "
                              f"(the run would silently use the schema defaults){hint}")
        if key in groups:
            v = o.value()
            values = list(getattr(v, "list", None) or []) if o.is_sweep_override() else [v]
            if o.is_sweep_override() and not o.is_discrete_sweep():  # range(): numbers, never option names
                values = [None]
            if any(not isinstance(x, str) or not x for x in values):
                raise ConfigError(f"'{o.input_line}': config group {key} takes an option name "
                                  f"(available: {', '.join(groups[key])})")
        if key.startswith(("hydra/launcher", "hydra/sweeper")) and not multirun:
            raise ConfigError(f"'{o.input_line}' only applies to a multirun: add -m (python run.py -m ...)")
        if o.is_sweep_override() and not multirun:
            raise ConfigError(f"'{o.input_line}' is a sweep: add -m (python run.py -m ...)")


def swept_keys(overrides: list[str]) -> list[str]:
    """Keys that a multirun command line sweeps (`seed=0,1`, `curriculum.zeta=0.5,0.9`)."""
    return [o.key_or_group for o in parse_overrides(overrides) if o.is_sweep_override()]


_VARIANT_SAFE = re.compile(r"[^A-Za-z0-9_.+=,-]")


def result_variant(task_overrides: list[str], swept: list[str]) -> str | None:
    """In a multirun that sweeps keys other than the path keys (exp, env, seed, ...), the folder name
    that keeps those jobs apart (`budget.total_steps=0`, `curriculum.zeta=0.5`); None otherwise."""
    keys = [k for k in dict.fromkeys(swept) if k not in PATH_KEYS and not k.startswith("hydra")]
    if not keys:
        return None
    parts = []
    for o in parse_overrides(task_overrides):
        if o.key_or_group in keys:
            parts.append(f"{o.key_or_group}={o.input_line.split('=', 1)[1] if '=' in o.input_line else ''}")
    if not parts:
        return None
    name = _VARIANT_SAFE.sub("_", ",".join(parts))
    if len(name) > 120 or ".." in name:
        name = "variant-" + hashlib.sha256(",".join(parts).encode()).hexdigest()[:12]
    return name


# ------------------------------------------------------------------------------------ pre-flight


def resolve_or_raise(cfg: DictConfig) -> None:
    """Resolve every value (interpolations, missing mandatory values); one line naming the key."""
    from omegaconf.errors import OmegaConfBaseException

    def walk(node: Any, prefix: str) -> None:
        for k in node.keys() if isinstance(node, DictConfig) else range(len(node)):
            full = f"{prefix}{k}"
            if full == "hydra":
                continue
            try:
                child = node[k]
            except OmegaConfBaseException as e:
                if isinstance(node, DictConfig) and OmegaConf.is_missing(node, k):
                    raise ConfigError(f"{full} is missing (a mandatory value: was its group deleted?)") from None
                msg = str(e).strip().splitlines()[0] if str(e).strip() else type(e).__name__
                raw = node._get_node(k)._value()  # the unresolved text, e.g. ${oops}
                raise ConfigError(f"{full}={raw}: {msg}") from None
            if isinstance(child, (DictConfig, ListConfig)):
                walk(child, full + ".")

    walk(cfg, "")


def _writable_dir(path: Path, what: str) -> None:
    """Create `path` (parents included) and write a probe file into it: ConfigError when that fails."""
    import tempfile

    try:
        path.mkdir(parents=True, exist_ok=True)
        fd, probe = tempfile.mkstemp(prefix=".write_probe.", dir=path)
        os.close(fd)
        os.unlink(probe)
    except OSError as e:
        raise ConfigError(f"{what}: cannot write to {path}: {e.strerror or type(e).__name__}"
                          f"{f' ({e.filename})' if e.filename and str(e.filename) != str(path) else ''}") from None


def check_paths(cfg: DictConfig, run_dir: str | Path | None = None) -> None:
    """Before any training: results_dir and the run dir must be writable (created if absent)."""
    _writable_dir(Path(str(cfg.results_dir)), "results_dir")
    if run_dir is not None:
        _writable_dir(Path(str(run_dir)), "runs_dir / run dir")


def check_launcher(cfg: DictConfig) -> None:
    """A SLURM launcher off a cluster fails deep inside submitit; say so in one line instead."""
    import shutil

    target = str(OmegaConf.select(cfg, "hydra.launcher._target_", default="") or "")
    if target.endswith("SlurmLauncher") and not (shutil.which("srun") or shutil.which("sbatch")):
        raise ConfigError("hydra/launcher is a SLURM launcher, but this machine has no srun / sbatch (not a SLURM "
                          "cluster); off a cluster use hydra/launcher=submitit_local or hydra/launcher=joblib")


def check_dirty(cfg: DictConfig) -> None:
    """A run whose results could be committed is refused on a tree with uncommitted changes unless
    allow_dirty=true (adadex.results.dirty_tree_refusal)."""
    from adadex.provenance import dirty_tree_refusal

    msg = dirty_tree_refusal(str(cfg.results_dir), bool(OmegaConf.select(cfg, "allow_dirty", default=False)))
    if msg:
        raise ConfigError(msg)


def preflight(cfg: DictConfig, overrides: list[str] | None = None, run_dir: str | Path | None = None,
              paths: bool = True) -> None:
    """Everything a single run checks before it starts: overrides, resolution, schema and ranges,
    writable output folders. `cfg` may carry the `hydra` node (it is skipped)."""
    if overrides is not None:
        check_overrides(overrides)
    resolve_or_raise(cfg)
    validate(cfg)
    from adadex.algos import algorithm  # the registered algorithms (imports the shipped ones: torch, the env)

    algorithm(cfg.algo.name)
    if paths:
        check_paths(cfg, run_dir)


# Set by Hydra (hydra.callbacks in conf/config.yaml) once the primary config composed and passed
# the pre-flight checks: run.py's cli() condenses errors raised before this point to one line.
COMPOSED = [False]
PREFLIGHT_ERROR: list[str | None] = [None]

try:
    from hydra.experimental.callback import Callback as _HydraCallback
except Exception:  # noqa: BLE001  pragma: no cover
    _HydraCallback = object  # type: ignore[misc,assignment]


def task_overrides(config: DictConfig) -> list[str]:
    """hydra.overrides.task as written (not resolved: an override may itself hold `${...}`)."""
    node = OmegaConf.select(config, "hydra.overrides.task", default=None)
    return [str(x) for x in OmegaConf.to_container(node, resolve=False)] if node is not None else []


def _refuse(e: ConfigError) -> None:
    """Callbacks' exceptions are turned into warnings by Hydra; SystemExit passes through."""
    PREFLIGHT_ERROR[0] = f"config error: {e}"
    raise SystemExit(2)


class ComposedCallback(_HydraCallback):  # type: ignore[misc,valid-type]
    def on_run_start(self, config: DictConfig, **kwargs: Any) -> None:
        try:
            overrides = task_overrides(config)
            preflight(config, overrides, paths=False)
            check_paths(config, str(config.hydra.run.dir))
            check_dirty(config)
        except ConfigError as e:
            _refuse(e)
        except Exception as e:  # noqa: BLE001 - Hydra would only warn; any surprise is still bad input here
            _refuse(ConfigError(f"{type(e).__name__}: {str(e).strip().splitlines()[0] if str(e).strip() else ''}"))
        COMPOSED[0] = True

    def on_multirun_start(self, config: DictConfig, **kwargs: Any) -> None:
        try:
            check_launcher(config)
            overrides = task_overrides(config)
            check_overrides(overrides, multirun=True)
            resolve_or_raise(config)  # the master config (swept keys at their defaults) must resolve
            try:  # the jobs check their own values; here only what every job shares
                results = str(config.results_dir)
                sweep_dir = str(config.hydra.sweep.dir)
            except Exception:  # noqa: BLE001 - swept or interpolated from swept keys: the jobs check
                results = sweep_dir = None
            if results is not None:
                _writable_dir(Path(results), "results_dir")
                _writable_dir(Path(sweep_dir), "runs_dir / hydra.sweep.dir")
                try:
                    allowed = bool(config.allow_dirty)
                except Exception:  # noqa: BLE001 - swept: each job checks its own value
                    allowed = True
                if not allowed:
                    check_dirty(config)
        except ConfigError as e:
            _refuse(e)
        except Exception as e:  # noqa: BLE001
            _refuse(ConfigError(f"{type(e).__name__}: {str(e).strip().splitlines()[0] if str(e).strip() else ''}"))
        COMPOSED[0] = True
