"""The grid a results folder should hold (each declared sweep's exps x envs x seeds, from conf/sweep/) and the
reports of what is missing or failed in it (the generated README's "Missing" and "Failed")."""

from __future__ import annotations

import re
from collections.abc import Iterable
from pathlib import Path

import pandas as pd

from adadex.analysis import paper
from adadex.analysis.aggregate import BROKEN, Results


def _parse_values(key: str, v) -> list[str]:
    """The values a sweeper param takes, parsed by Hydra's own override grammar (a,b / range() / choice())."""
    if isinstance(v, (list, tuple)):
        return [str(x) for x in v]
    from hydra.core.override_parser.overrides_parser import OverridesParser
    from hydra.errors import HydraException

    try:
        o = OverridesParser.create().parse_overrides([f"{key}={v}"])[0]
    except HydraException:
        return []
    return list(o.sweep_string_iterator()) if o.is_sweep_override() else [o.get_value_element_as_str()]


def sweep_definition(sweep: str, sweep_dirs: Iterable[Path]) -> dict[str, list[str]]:
    """Best effort: {'exp', 'env', 'seed'} value lists from a Hydra sweep preset's `hydra.sweeper.params`."""
    try:
        import yaml
    except ImportError:  # pragma: no cover
        return {}
    for d in sweep_dirs:
        for ext in ("yaml", "yml"):
            p = Path(d) / f"{sweep}.{ext}"
            if not p.is_file():
                continue
            try:
                cfg = yaml.safe_load(p.read_text()) or {}
                params = cfg.get("hydra", {}).get("sweeper", {}).get("params", {}) or {}
            except (yaml.YAMLError, AttributeError, OSError):
                return {}
            out: dict[str, list[str]] = {}
            for k, v in params.items():
                name = str(k).lstrip("+~").split("/")[-1]
                if name in ("exp", "env", "seed"):
                    out[name] = _parse_values(name, v)
            return out
    return {}


def expected_grid(results: Results, sweep_dirs: Iterable[Path] | None = None) -> pd.DataFrame:
    """The (sweep, exp, env, seed) that each sweep with runs defines.

    exps/envs/seeds: the sweep's definition (conf/sweep/<sweep>.yaml, `hydra.sweeper.params`) where one
    parses; for the paper's table sweeps without one, the paper's rows (Tables I/II, the curriculum figure's
    sugar envs) and the seeds seen. A sweep with neither (a free-named check like `update_check`) defines
    no grid, so it has no missing cells; runs outside a sweep's definition are not expected either.
    """
    if sweep_dirs is None:
        sweep_dirs = [paper.REPO_ROOT / "conf" / "sweep", paper.REPO_ROOT / "sweeps"]
    sweep_dirs = list(sweep_dirs)
    runs = results.runs
    rows = []
    if runs.empty:
        return pd.DataFrame(columns=["sweep", "exp", "env", "seed"])
    specs = {s.sweep: s for s in paper.ENV_TABLES}
    for sweep, g in runs.groupby("sweep", sort=True):
        d = sweep_definition(sweep, sweep_dirs)
        seeds = sorted({int(s) for s in d.get("seed", []) if re.fullmatch(r"-?\d+", s)} or set(g["seed"].dropna().astype(int)))
        if sweep in specs:
            exps = d.get("exp") or [e for e, _ in specs[sweep].rows]
            envs = d.get("env") or list(paper.ENVS)
        elif sweep == paper.CURRICULUM_SWEEP:
            exps = d.get("exp") or sorted(set(g["exp"]))
            envs = d.get("env") or list(paper.CURRICULUM_ENVS)
        elif d.get("exp") or d.get("env"):
            exps = d.get("exp") or sorted(set(g["exp"]))
            envs = d.get("env") or sorted(set(g["env"]))
        else:
            continue
        for exp in exps:
            for env in envs:
                for seed in seeds:
                    rows.append((sweep, exp, env, seed))
    return pd.DataFrame(rows, columns=["sweep", "exp", "env", "seed"])


def missing_report(results: Results, sweep_dirs: Iterable[Path] | None = None) -> list[str]:
    """One line per cell of a sweep's definition (expected_grid) with missing seeds (failed runs count as
    missing: they give no number). A cell is checked at each budget it has runs in; a cell without any run
    is one line, whatever budgets the rest of the sweep used."""
    grid = expected_grid(results, sweep_dirs)
    if grid.empty:
        return []
    runs = results.runs
    ok = results.ok
    have = set(zip(ok["sweep"], ok["budget"], ok["exp"], ok["env"], ok["seed"].astype("Int64")))
    lines = []
    for (sweep, exp, env), g in grid.groupby(["sweep", "exp", "env"], sort=True):
        want = sorted(g["seed"])
        budgets = sorted(set(runs[(runs["sweep"] == sweep) & (runs["exp"] == exp) & (runs["env"] == env)]["budget"]))
        if not budgets:
            lines.append(f"missing cell {sweep}/{exp}/{env}: no run at any budget (seeds {_seeds(want)})")
            continue
        for budget in budgets:
            miss = [s for s in want if (sweep, budget, exp, env, s) not in have]
            if not miss:
                continue
            if len(miss) == len(want):
                lines.append(f"missing cell {sweep}/{exp}/{env} (budget {budget}): no successful run (seeds {_seeds(miss)})")
            else:
                lines.append(f"missing seeds {_seeds(miss)} in {sweep}/{exp}/{env} (budget {budget}): "
                             f"{len(want) - len(miss)}/{len(want)} present")
    return lines


def _seeds(seeds: list[int]) -> str:
    return ",".join(str(s) for s in seeds)


def failed_report(results: Results) -> list[str]:
    """One line per failed run and per later failed attempt (broken runs: Results.broken)."""
    failed = results.failed[results.failed["status"] != BROKEN]
    lines = [f"failed run {r.run_dir}: {r.error or 'status failed'}" for r in failed.itertuples()]
    later = results.ok[results.ok["later_failure"].notna()]
    lines += [f"later attempt failed in {r.run_dir} ({r.later_failure}); its previous ok result is used" for r in later.itertuples()]
    return lines
