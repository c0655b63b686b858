"""Collect run results (results/**/metrics.json, FAILED.json, curve.csv, TensorBoard events) into tables.

One run = one directory `<sweep>/<exp>/<env>/seed_<k>/`. A cell = (sweep, exp, env, budget): runs of
different budgets are never averaged together (split by default, or refused with `strict_budget`).
Std over seeds is the sample std (ddof=1); a cell with a single seed has no std (NaN).
"""

from __future__ import annotations

import json
import math
import re
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from adadex.analysis import paper

STD_DDOF = 1
CURVE_COLUMNS = ("step", "success_rate", "sigma", "demo_progress", "contact_rate")
TB_TAG_PREFIX = "curve/"
CELL_KEYS = ["sweep", "exp", "env", "budget"]
RUN_COLUMNS = [
    "sweep", "exp", "env", "seed", "budget", "status", "test_success_rate", "total_steps", "test_episodes",
    "git_commit", "sigma_reached_1_step", "error", "later_failure", "run_dir",
]
# FAILED.json (a run that died before metrics) or failed.json (run.py: a later attempt failed, good metrics kept)
FAILED_NAMES = ("FAILED.json", "failed.json")


class MixedBudgetError(ValueError):
    """A (sweep, exp, env) cell holds runs of more than one budget."""


@dataclass
class Results:
    """Everything read from one results root."""

    root: Path
    runs: pd.DataFrame  # one row per run dir (RUN_COLUMNS), ok and failed
    selection: dict[str, dict] = field(default_factory=dict)  # backend -> parsed selection.json
    selection_paths: dict[str, str] = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)

    @property
    def ok(self) -> pd.DataFrame:
        return self.runs[self.runs["status"] == "ok"]

    @property
    def failed(self) -> pd.DataFrame:
        return self.runs[self.runs["status"] != "ok"]

    @property
    def empty(self) -> bool:
        return self.runs.empty and not self.selection


# ----------------------------------------------------------------------------------------------- reading


def _seed_from(name: str) -> int | None:
    m = re.fullmatch(r"seed_?(-?\d+)", name)
    return int(m.group(1)) if m else None


def _path_keys(run_dir: Path, root: Path) -> dict:
    """sweep/exp/env/seed from `<sweep>/<exp>/<env>/seed_<k>` (sweep = root name when the path is shorter)."""
    parts = run_dir.relative_to(root).parts
    keys: dict = {"seed": _seed_from(parts[-1]) if parts else None}
    if len(parts) >= 2:
        keys["env"] = parts[-2]
    if len(parts) >= 3:
        keys["exp"] = parts[-3]
    keys["sweep"] = parts[-4] if len(parts) >= 4 else root.name
    return keys


def _read_json(path: Path) -> tuple[dict | None, str | None]:
    try:
        data = json.loads(path.read_text())
    except (OSError, ValueError) as e:
        return None, f"unreadable {path.name}: {type(e).__name__}: {e}".splitlines()[0]
    if not isinstance(data, dict):
        return None, f"unreadable {path.name}: not a JSON object"
    return data, None


def _float_or_nan(x) -> float:
    try:
        v = float(x)
    except (TypeError, ValueError):
        return math.nan
    return v


def _run_record(run_dir: Path, root: Path) -> dict:
    keys = _path_keys(run_dir, root)
    rec: dict = {c: None for c in RUN_COLUMNS}
    rec.update(keys)
    rec["run_dir"] = run_dir.relative_to(root).as_posix()
    rec["status"] = "ok"
    metrics_path = run_dir / "metrics.json"
    data: dict = {}
    errors: list[str] = []
    if metrics_path.is_file():
        m, err = _read_json(metrics_path)
        if err:
            errors.append(err)
        else:
            data.update(m)
    metrics_ok = bool(data) and str(data.get("status", "ok")).lower() == "ok"
    for failed_path in (run_dir / n for n in FAILED_NAMES):
        if not failed_path.is_file():
            continue
        f, err = _read_json(failed_path)
        msg = err or str((f or {}).get("error", f"{failed_path.name} present"))
        if metrics_ok:  # a later attempt failed; run.py keeps the previous good metrics.json, and so do we
            rec["later_failure"] = f"{failed_path.name}: {msg}"
            continue
        rec["status"] = "failed"
        errors.append(msg)
        for k, v in (f or {}).items():
            data.setdefault(k, v)
    if isinstance(data.get("budget"), dict):  # a whole budget config: its name identifies it
        data["budget"] = data["budget"].get("name")
    for k in ("sweep", "exp", "env", "budget", "git_commit", "error"):
        if data.get(k) not in (None, ""):
            rec[k] = str(data[k])
    if data.get("seed") is not None:
        try:
            rec["seed"] = int(data["seed"])
        except (TypeError, ValueError):
            errors.append(f"bad seed {data['seed']!r}")
    if str(data.get("status", "ok")).lower() != "ok":
        rec["status"] = "failed"
    rec["test_success_rate"] = _float_or_nan(data.get("test_success_rate"))
    rec["total_steps"] = _float_or_nan(data.get("total_steps"))
    rec["test_episodes"] = _float_or_nan(data.get("test_episodes"))
    rec["sigma_reached_1_step"] = _float_or_nan(data.get("sigma_reached_1_step", data.get("sigma_full_step")))
    if rec["status"] == "ok":
        if not data:
            errors.append("no metrics.json")
        elif not np.isfinite(rec["test_success_rate"]):
            errors.append("metrics.json has no numeric test_success_rate")
        elif not 0.0 <= rec["test_success_rate"] <= 1.0:
            errors.append(f"test_success_rate {rec['test_success_rate']} outside 0..1")
        if errors:
            rec["status"] = "failed"
    if errors:
        rec["error"] = "; ".join(e for e in ([rec["error"]] if rec["error"] else []) + errors if e)
    if rec["budget"] is None:
        rec["budget"] = "unknown"
    for k in ("sweep", "exp", "env"):
        if rec[k] is None:
            rec[k] = "unknown"
    return rec


def load_results(root: str | Path) -> Results:
    """Read every run and selection file under `root` (sorted, so the order never depends on the file system)."""
    root = Path(root)
    notes: list[str] = []
    if not root.is_dir():
        return Results(root=root, runs=pd.DataFrame(columns=RUN_COLUMNS), notes=[f"results directory {root} does not exist"])
    run_dirs = sorted({p.parent for name in ("metrics.json", *FAILED_NAMES) for p in root.rglob(name)})
    records = [_run_record(d, root) for d in run_dirs]
    runs = pd.DataFrame(records, columns=RUN_COLUMNS)
    if not runs.empty:
        runs = runs.sort_values(["sweep", "exp", "env", "budget", "seed", "run_dir"], na_position="last", kind="mergesort")
        runs = runs.reset_index(drop=True)
        dup = runs[runs["status"] == "ok"].duplicated(CELL_KEYS + ["seed"], keep=False)
        for r in runs[runs["status"] == "ok"][dup].itertuples():
            notes.append(f"duplicate seed {r.seed} in {r.sweep}/{r.exp}/{r.env} (budget {r.budget}): {r.run_dir}")
    selection: dict[str, dict] = {}
    selection_paths: dict[str, str] = {}
    for p in sorted(root.rglob("selection.json")):
        data, err = _read_json(p)
        rel = p.relative_to(root).as_posix()
        if err:
            notes.append(f"selection file {rel}: {err}")
            continue
        backend = str(data.get("backend") or p.parent.name)
        if backend in selection:
            notes.append(f"selection backend {backend!r} appears twice; using {selection_paths[backend]}, ignoring {rel}")
            continue
        selection[backend], selection_paths[backend] = data, rel
    return Results(root=root, runs=runs, selection=selection, selection_paths=selection_paths, notes=notes)


# ------------------------------------------------------------------------------------------- aggregation


def check_budgets(runs: pd.DataFrame, strict: bool = False) -> list[str]:
    """Cells (sweep, exp, env) holding several budgets: raise MixedBudgetError if strict, else return notes."""
    notes = []
    if runs.empty:
        return notes
    for (sweep, exp, env), g in runs.groupby(["sweep", "exp", "env"], sort=True):
        budgets = sorted(set(g["budget"]))
        if len(budgets) > 1:
            msg = f"cell {sweep}/{exp}/{env} mixes budgets {', '.join(budgets)}"
            if strict:
                raise MixedBudgetError(msg + " (rerun without --strict-budget to split the cell by budget)")
            notes.append(msg + ": split into one cell per budget")
    return notes


def _commits(values: Iterable) -> str:
    cs = sorted({str(v) for v in values if v not in (None, "") and not (isinstance(v, float) and math.isnan(v))})
    return ",".join(c[:10] for c in cs) if cs else "unknown"


def aggregate(results: Results | pd.DataFrame, strict_budget: bool = False) -> pd.DataFrame:
    """One row per cell (sweep, exp, env, budget): mean/std (percent, ddof=1) and n over ok seeds, failed count."""
    runs = results.runs if isinstance(results, Results) else results
    cols = CELL_KEYS + ["mean_pct", "std_pct", "n", "seeds", "n_failed", "total_steps", "git_commit"]
    if runs.empty:
        return pd.DataFrame(columns=cols)
    check_budgets(runs, strict=strict_budget)
    rows = []
    for key, g in runs.groupby(CELL_KEYS, sort=True):
        ok = g[g["status"] == "ok"]
        vals = ok["test_success_rate"].to_numpy(dtype=float) * 100.0
        n = len(vals)
        mean = float(np.mean(vals)) if n else math.nan
        std = float(np.std(vals, ddof=STD_DDOF)) if n > STD_DDOF else math.nan
        steps = sorted({int(s) for s in ok["total_steps"] if np.isfinite(s)})
        rows.append(
            dict(
                zip(CELL_KEYS, key),
                mean_pct=mean,
                std_pct=std,
                n=n,
                seeds=",".join(str(int(s)) for s in sorted(ok["seed"].dropna())),
                n_failed=int((g["status"] != "ok").sum()),
                total_steps=",".join(str(s) for s in steps),
                git_commit=_commits(g["git_commit"]),
            )
        )
    return pd.DataFrame(rows, columns=cols)


# -------------------------------------------------------------------------------------- expected grid


def _parse_values(v) -> list[str]:
    if isinstance(v, (list, tuple)):
        return [str(x) for x in v]
    s = str(v).strip()
    m = re.fullmatch(r"range\(\s*(-?\d+)\s*(?:,\s*(-?\d+)\s*)?(?:,\s*(-?\d+)\s*)?\)", s)
    if m:  # Hydra's range(stop) / range(start, stop[, step])
        a, b, c = (0, int(m.group(1)), 1) if m.group(2) is None else (int(m.group(1)), int(m.group(2)), int(m.group(3) or 1))
        return [str(x) for x in range(a, b, c)]
    return [x.strip() for x in s.split(",") if x.strip()]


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
                    out[name] = _parse_values(v)
            return out
    return {}


def expected_grid(results: Results, sweep_dirs: Iterable[Path] | None = None) -> pd.DataFrame:
    """Expected (sweep, budget, exp, env, seed) for every sweep that has runs.

    exps/envs: the sweep definition if one parses, else the paper's table rows (Tables I/II, the
    curriculum figure's sugar envs) joined with what was seen; seeds: the definition, else every seed
    seen anywhere in that sweep and budget. Free-named sweeps expect only the (exp, env) pairs seen.
    """
    if sweep_dirs is None:
        sweep_dirs = [paper.REPO_ROOT / "conf" / "sweep", paper.REPO_ROOT / "sweeps"]
    sweep_dirs = list(sweep_dirs)
    runs = results.runs
    rows = []
    if runs.empty:
        return pd.DataFrame(columns=["sweep", "budget", "exp", "env", "seed"])
    specs = {s.sweep: s for s in paper.ENV_TABLES}
    for (sweep, budget), g in runs.groupby(["sweep", "budget"], sort=True):
        d = sweep_definition(sweep, sweep_dirs)
        seeds = sorted({int(s) for s in d.get("seed", []) if re.fullmatch(r"-?\d+", s)} or set(g["seed"].dropna().astype(int)))
        seen_exps, seen_envs = sorted(set(g["exp"])), sorted(set(g["env"]))
        if sweep in specs or sweep == paper.CURRICULUM_SWEEP:
            if sweep in specs:
                exps = d.get("exp") or [e for e, _ in specs[sweep].rows]
                envs = d.get("env") or list(paper.ENVS)
            else:
                exps = d.get("exp") or seen_exps
                envs = d.get("env") or list(paper.CURRICULUM_ENVS)
            exps = sorted(set(exps) | set(seen_exps))
            envs = sorted(set(envs) | set(seen_envs))
            pairs = [(e, v) for e in exps for v in envs]
        elif d.get("exp") or d.get("env"):
            pairs = [(e, v) for e in (d.get("exp") or seen_exps) for v in (d.get("env") or seen_envs)]
        else:
            pairs = sorted(set(zip(g["exp"], g["env"])))
        for exp, env in pairs:
            for seed in seeds:
                rows.append((sweep, budget, exp, env, seed))
    return pd.DataFrame(rows, columns=["sweep", "budget", "exp", "env", "seed"])


def missing_report(results: Results, sweep_dirs: Iterable[Path] | None = None) -> list[str]:
    """One line per cell with missing seeds (failed runs count as missing: they give no number)."""
    grid = expected_grid(results, sweep_dirs)
    if grid.empty:
        return []
    ok = results.ok
    have = set(zip(ok["sweep"], ok["budget"], ok["exp"], ok["env"], ok["seed"].astype("Int64")))
    lines = []
    for (sweep, budget, exp, env), g in grid.groupby(["sweep", "budget", "exp", "env"], sort=True):
        want = sorted(g["seed"])
        miss = [s for s in want if (sweep, budget, exp, env, s) not in have]
        if not miss:
            continue
        if len(miss) == len(want):
            lines.append(f"missing cell {sweep}/{exp}/{env} (budget {budget}): no successful run (seeds {_seeds(miss)})")
        else:
            lines.append(f"missing seeds {_seeds(miss)} in {sweep}/{exp}/{env} (budget {budget}): {len(want) - len(miss)}/{len(want)} present")
    return lines


def _seeds(seeds: list[int]) -> str:
    return ",".join(str(s) for s in seeds)


def failed_report(results: Results) -> list[str]:
    lines = [f"failed run {r.run_dir}: {r.error or 'status failed'}" for r in results.failed.itertuples()]
    later = results.ok[results.ok["later_failure"].notna()]
    lines += [f"later attempt failed in {r.run_dir} ({r.later_failure}); its previous ok result is used" for r in later.itertuples()]
    return lines


# ------------------------------------------------------------------------------------------------ curves


def _read_tb_curve(run_dir: Path) -> pd.DataFrame | None:
    files = sorted(run_dir.rglob("events.out.tfevents*"))
    if not files:
        return None
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    series: dict[str, dict[int, float]] = {}
    for f in files:
        acc = EventAccumulator(str(f), size_guidance={"scalars": 0})
        acc.Reload()
        for tag in acc.Tags().get("scalars", []):
            if not tag.startswith(TB_TAG_PREFIX):
                continue
            col = tag[len(TB_TAG_PREFIX):]
            for ev in acc.Scalars(tag):
                series.setdefault(col, {})[int(ev.step)] = float(ev.value)
    if not series:
        return None
    steps = sorted({s for d in series.values() for s in d})
    data = {"step": steps}
    for col in sorted(series):
        data[col] = [series[col].get(s, math.nan) for s in steps]
    return pd.DataFrame(data)


def load_curve(run_dir: str | Path) -> pd.DataFrame | None:
    """curve.csv of a run (sorted by step), or its TensorBoard `curve/*` scalars when only those exist."""
    run_dir = Path(run_dir)
    p = run_dir / "curve.csv"
    df = None
    if p.is_file():
        try:
            df = pd.read_csv(p)
        except (OSError, ValueError, pd.errors.ParserError):
            df = None
    if df is None or "step" not in df.columns:
        df = _read_tb_curve(run_dir)
    if df is None or df.empty or "step" not in df.columns:
        return None
    return df.sort_values("step", kind="mergesort").reset_index(drop=True)


def load_trace(run_dir: str | Path) -> pd.DataFrame | None:
    """episode_trace.csv (step, fingertip_dist_pregrasp, obj_height) of a run, if written."""
    p = Path(run_dir) / "episode_trace.csv"
    if not p.is_file():
        return None
    try:
        df = pd.read_csv(p)
    except (OSError, ValueError, pd.errors.ParserError):
        return None
    if not {"step", "fingertip_dist_pregrasp", "obj_height"} <= set(df.columns):
        return None
    return df.sort_values("step", kind="mergesort").reset_index(drop=True)


def sigma_reached_1(run: pd.Series | object, curve: pd.DataFrame | None) -> float:
    """Step where sigma first reaches 1: metrics' sigma_reached_1_step, else from the curve; NaN if never."""
    v = getattr(run, "sigma_reached_1_step", math.nan)
    if v is not None and np.isfinite(v):
        return float(v)
    if curve is not None and "sigma" in curve.columns:
        hit = curve[curve["sigma"] >= 1.0 - 1e-6]
        if not hit.empty:
            return float(hit["step"].iloc[0])
    return math.nan


def selection_matrix(sel: dict) -> pd.DataFrame:
    """Rows (task, skill, selected, trials, p_pct, success, success_pct) from a selection.json."""
    rows = []
    for task in sorted(sel.get("tasks", {})):
        t = sel["tasks"][task] or {}
        selected = {str(k): int(v) for k, v in (t.get("selected") or {}).items()}
        trials = int(t.get("trials") or sum(selected.values()) or 0)
        success = t.get("success")
        succ_pct = 100.0 * float(success) / trials if (success is not None and trials) else math.nan
        for skill in sorted(set(selected) | set(paper.SKILLS)):
            k = selected.get(skill, 0)
            rows.append(
                dict(task=task, skill=skill, selected=k, trials=trials, p_pct=100.0 * k / trials if trials else math.nan,
                     success=success, success_pct=succ_pct)
            )
    return pd.DataFrame(rows, columns=["task", "skill", "selected", "trials", "p_pct", "success", "success_pct"])
