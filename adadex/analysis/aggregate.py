"""Collect run results (results/**/metrics.json, FAILED.json, curve.csv, TensorBoard events) into tables.

One run = one directory `<sweep>/<exp>/<env>/seed_<k>/`. A cell = (sweep, exp, env, budget, reference):
runs of different budgets are never averaged together (split by default, or refused with `strict_budget`),
nor runs made with different robot references (`reference` = the version label of `reference_hash`;
results without one were made before References v2 and are version 1, adadex/data/reference_versions_v1.json).
Std over seeds is the sample std (ddof=1); a cell with a single seed has no std (NaN).

Broken files are never data (`Results.broken`, one line per file): an unreadable metrics.json / FAILED.json /
config.yaml, or a rate (test_success_rate, test_held_rate) that is not a JSON number (a string "0.9" included),
NaN / inf, or outside 0..1, makes the run `broken` (status), counted in its cell as broken, never as a value;
a truncated or corrupt curve.csv / episode_trace.csv (run_curves.read_numeric_csv) is not drawn, the run's metrics stay.

Provenance tags per cell (`tags`, explained in every caption, TAG_LEGEND):
d = a run from a tree with uncommitted changes (git_commit ends in -dirty);
h = tested before the history-independence fix (commit HISTORY_FIX_COMMIT): its test episodes ran one
    after another in one env whose physics kept state from the previous episode;
f = fixed pose (test sigma 0): every test episode of a seed is one deterministic case, so n counts seeds
    of one case each (the paper's fixed-pose protocol; the episode count is not a sample size);
s = the tested edit was selected on held-out episodes that are, at sigma 0, the test case itself;
o = tested at sigma > 0 before the start-clearance fix (commit START_FIX_COMMIT): some of its test poses started
    inside the robot and were thrown away in the first step, whatever the policy did.
"""

from __future__ import annotations

import functools
import math
import re
import subprocess
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from adadex.analysis import paper
from adadex.analysis.reference_labels import (
    current_reference_label,
    effective_reference_hash,
    reference_label,
)
from adadex.analysis.run_curves import CURVE_REQUIRED, read_json_object, read_numeric_csv
from adadex.results import TRACE_COLUMNS

STD_DDOF = 1
CELL_KEYS = ["sweep", "exp", "env", "budget", "reference"]
RUN_COLUMNS = [
    "sweep", "exp", "env", "seed", "budget", "status", "test_success_rate", "total_steps", "test_episodes",
    "git_commit", "sigma_reached_1_step", "error", "later_failure", "run_dir",
    "reference", "reference_hash", "test_commit", "dirty", "before_history_fix", "fixed_pose", "selected_on_test", "before_start_fix",
    "test_cases", "curriculum_mode", "zeta", "reward_kind", "test_held_rate", "test_hold_s", "lifted_once_only", "algo_name",
]
BROKEN = "broken"  # run status of a run with a broken file (failed runs: "failed"; good ones: "ok")
# Columns read from the run's resolved config (config.yaml beside metrics.json; older runs have none):
# the analysis groups by these, never by parsing a preset's name. Older runs have none (None / NaN).
CONFIG_COLUMNS = {"curriculum_mode": "curriculum.mode", "zeta": "curriculum.zeta", "reward_kind": "reward.kind",
                  "algo_name": "algo.name"}
# Sub-folders of a results root that hold no table data (probes, diagnoses, benchmark lines): never read as runs.
NOT_TABLE_DATA = ("diagnosis", "bench")


@dataclass(frozen=True)
class Source:
    """What one table or figure is built from: its sweep folders under the results root and the budgets it
    shows (None: every budget it finds, each in its own block / column)."""

    outputs: str  # the generated files it makes (paper_tables/generated/)
    sweeps: tuple[str, ...]
    budgets: tuple[str, ...] | None = None
    # only like with like: runs on today's shipped reference, from a clean tree, tested after the history and
    # start fixes; the others stay in results/ as history and are listed as skipped, never mixed into a cell [ours]
    current_only: bool = False


# The one mapping from each table / figure to what it reads (`make tables` reads nothing else; every other
# folder and every run at a budget no entry of its folder declares is skipped, with its reason, in
# Results.skipped). summary.*, claims.*, figures/curves_*, figures/following_vs_mapping_* and
# figures/beyond_diagnosis_ours.png are built from every run these entries give (DERIVED_OUTPUTS).
TABLE_SOURCES: dict[str, Source] = {
    "Table I": Source("table1_main.md/.tex, figures/bars_ours_vs_paper_table1_main_*", ("main_table",), ("cpu", "paper"),
                      current_only=True),
    "Table II": Source("table2_ablation.md/.tex, figures/bars_ours_vs_paper_table2_ablation_*", ("ablation_table",),
                       ("cpu", "paper"), current_only=True),
    "curriculum figure": Source("figures/curriculum_*", ("curriculum_figure",), ("cpu", "paper"), current_only=True),
    "Tables III and IV": Source("table3_skill_selection.*, table4_selection_success.* (selection.json files)", ("selection",)),
    "budget probe": Source("figures/curves_cpu_repro_budget_* (adadex.analysis.budget)", ("cpu_repro_budget",),
                           ("cpu_1m",)),
    "Beyond the paper": Source("beyond_paper.md, figures/beyond_curves*.png", ("beyond",)),
    "edit policy": Source("edit_policy.md, figures/edit_policy_curves.png", ("beyond", "beyond_residual_baselines")),
    "skill library": Source("figures/curves_skills_* (the policies Table IV executes)", ("skills",)),
    "real conditions": Source("real_conditions.md (the edit policy, 8 envs x 5 seeds)", ("real_conditions",)),
}
DERIVED_OUTPUTS = ("summary.md/.csv, claims.md/.csv, figures/curves_*, figures/following_vs_mapping_*, "
                   "figures/beyond_diagnosis_ours.png: every run the sources give")


def sweep_folder(root: str | Path | None, sweep: str) -> str:
    """`<root>/<sweep>/`: the folder a sweep's runs are looked for in (named by every skip message)."""
    return f"{Path(root if root is not None else 'results').as_posix()}/{sweep}/"


def source_lines(sources: dict[str, Source] | None = None) -> list[str]:
    """One line per table / figure: what it reads (for the generated index)."""
    sources = TABLE_SOURCES if sources is None else sources
    out = []
    for name, s in sources.items():
        budgets = ", ".join(f"`{b}`" for b in s.budgets) if s.budgets else "every budget"
        out.append(f"{name} ({s.outputs}): {', '.join(f'`{w}/`' for w in s.sweeps)}, {budgets}")
    return out + [DERIVED_OUTPUTS]


def _folder_reason(name: str) -> str:
    """Why a results sub-folder that no source declares is not read."""
    if name == "diagnosis":
        return "diagnosis, read by no table"
    if name == "bench":
        return "benchmark lines, read by no table"
    try:
        from adadex.run_identity import table_sweeps

        declared = name in table_sweeps()
    except Exception:  # noqa: BLE001 - no config tree: only the reason's wording changes
        declared = False
    if declared:
        return "a declared sweep (conf/sweep) that no table or figure reads"
    return "not a sweep folder any table or figure declares (aggregate.TABLE_SOURCES)"


def _not_current(sources: dict[str, Source], folder: str, rec: dict) -> str | None:
    """Why a run of a folder whose tables take only like with like (Source.current_only) is history, or None."""
    if not any(s.current_only and folder in s.sweeps for s in sources.values()):
        return None
    why = []
    now = current_reference_label(rec.get("env"))
    if now is not None and rec.get("reference") != now:
        why.append(f"reference {rec.get('reference')} (the shipped one is {now})")
    if rec.get("dirty"):
        why.append("a dirty tree")
    if rec.get("before_history_fix"):
        why.append("tested before the history-independence fix")
    if rec.get("before_start_fix"):
        why.append("tested before the start-clearance fix")
    return ", ".join(why) or None


def _budget_reader(sources: dict[str, Source], folder: str, budget: str) -> str | None:
    """None when some source reading `folder` shows `budget`, else why not ("Table I declares cpu, paper")."""
    readers = [(name, s) for name, s in sources.items() if folder in s.sweeps]
    if any(s.budgets is None or budget in s.budgets for _, s in readers):
        return None
    return "; ".join(f"{name} declares {', '.join(s.budgets or ())}" for name, s in readers)
# Episodes became independent of the previous one in the same env at this commit (docs/history.md).
HISTORY_FIX_COMMIT = "460bee0"
START_FIX_COMMIT = "e30277f"  # initial poses inside the robot are drawn again (docs/envs.md)
TAG_LEGEND = {
    "d": "from a tree with uncommitted changes (commit -dirty)",
    "h": "tested before the history-independence fix (460bee0): test episodes ran back to back in one env that kept "
         "physics state from the previous episode",
    "f": "fixed pose (test sigma 0, the paper's fixed-pose protocol): each seed's test episodes are one deterministic "
         "case, so n = seeds, one case each",
    "s": "edit selected on held-out episodes that are, at sigma 0, the test case itself",
    "o": "tested at sigma > 0 before the start-clearance fix (e30277f): some test poses started inside the robot",
    "l": "lifted at some step (test_success_rate): tested before the held rate was measured, in episodes that "
         "ended at the first success; elsewhere a cell is the held rate (above 0.20 m at the episode's last step)",
}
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
    broken: list[str] = field(default_factory=list)  # "<path>: <problem> (<what was done>)", one per broken file
    skipped: list[str] = field(default_factory=list)  # "<folder or run>: <reason>", one per folder / run not read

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


@functools.lru_cache(maxsize=512)
def after_history_fix(commit: str | None) -> bool | None:
    """True when `commit` (the code that ran the test) contains the history-independence fix; None when
    git cannot tell (no repository, unknown commit)."""
    return contains_commit(commit, HISTORY_FIX_COMMIT)


@functools.lru_cache(maxsize=4096)
def contains_commit(commit: str | None, fix: str) -> bool | None:
    """True when `commit` has `fix` among its ancestors (or is it); None when git cannot tell."""
    sha = str(commit or "").removesuffix("-dirty")
    if not re.fullmatch(r"[0-9a-f]{7,40}", sha):
        return None
    try:
        r = subprocess.run(["git", "merge-base", "--is-ancestor", fix, sha], cwd=paper.REPO_ROOT,
                           capture_output=True, text=True, timeout=10)
    except Exception:  # noqa: BLE001
        return None
    return {0: True, 1: False}.get(r.returncode)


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


def _float_or_nan(x) -> float:
    try:
        v = float(x)
    except (TypeError, ValueError):
        return math.nan
    return v


def _rate(data: dict, key: str) -> tuple[float, str | None]:
    """A 0..1 rate of metrics.json, strictly: absent / null -> (NaN, None); anything but a finite JSON number
    in 0..1 (a string "0.9", a bool, NaN, 1.7) -> a problem, so a corrupt value is never coerced into data."""
    v = data.get(key)
    if v is None:
        return math.nan, None
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        return math.nan, f"{key} {v!r} is a {type(v).__name__}, not a number"
    v = float(v)
    if not math.isfinite(v):
        return math.nan, f"{key} is {v}, not a finite number"
    if not 0.0 <= v <= 1.0:
        return v, f"{key} {v:g} outside 0..1"
    return v, None


def _run_record(run_dir: Path, root: Path) -> dict:
    keys = _path_keys(run_dir, root)
    rec: dict = {c: None for c in RUN_COLUMNS}
    rec.update(keys)
    rec["run_dir"] = run_dir.relative_to(root).as_posix()
    rec["status"] = "ok"
    metrics_path = run_dir / "metrics.json"
    data: dict = {}
    errors: list[str] = []
    broken: dict[str, list[str]] = {}  # file name -> its problems (the run becomes BROKEN)
    if metrics_path.is_file():
        m, err = read_json_object(metrics_path)
        if err:
            broken.setdefault(metrics_path.name, []).append(err)
        else:
            data.update(m)
    metrics_ok = bool(data) and str(data.get("status", "ok")).lower() == "ok"
    for failed_path in (run_dir / n for n in FAILED_NAMES):
        if not failed_path.is_file():
            continue
        f, err = read_json_object(failed_path)
        msg = err or str((f or {}).get("error", f"{failed_path.name} present"))
        if metrics_ok:  # a later attempt failed; run.py keeps the previous good metrics.json, and so do we
            rec["later_failure"] = f"{failed_path.name}: {msg}"
            continue
        rec["status"] = "failed"
        if err:
            broken.setdefault(failed_path.name, []).append(err)
        else:
            errors.append(msg)
        for k, v in (f or {}).items():
            data.setdefault(k, v)
    _config_fields(rec, run_dir, broken.setdefault("config.yaml", []))
    if isinstance(data.get("budget"), dict):  # a whole budget config: its name identifies it
        data["budget"] = data["budget"].get("name")
    for k in ("sweep", "exp", "env", "budget", "git_commit", "error"):
        if data.get(k) not in (None, ""):
            rec[k] = str(data[k])
    if data.get("seed") is not None:
        try:
            rec["seed"] = int(data["seed"])
        except (TypeError, ValueError):
            broken.setdefault(metrics_path.name, []).append(f"bad seed {data['seed']!r}")
    if str(data.get("status", "ok")).lower() != "ok":
        rec["status"] = "failed"
    for key in ("test_success_rate", "test_held_rate"):
        rec[key], err = _rate(data, key)
        if err and rec["status"] == "ok":  # a failed run's values are no data either way
            broken.setdefault(metrics_path.name, []).append(err)
    rec["lifted_once_only"] = not np.isfinite(rec["test_held_rate"])
    rec["test_hold_s"] = _float_or_nan(data.get("test_hold_s", 0.0))  # s of the test's hold (0: held at the horizon)
    rec["total_steps"] = _float_or_nan(data.get("total_steps"))
    rec["test_episodes"] = _float_or_nan(data.get("test_episodes"))
    rec["sigma_reached_1_step"] = _float_or_nan(data.get("sigma_reached_1_step", data.get("sigma_full_step")))
    _provenance(rec, data)
    if rec["status"] == "ok" and not broken.get(metrics_path.name) and data.get("test_success_rate") is None:
        broken.setdefault(metrics_path.name, []).append("no test_success_rate")
    broken = {name: probs for name, probs in broken.items() if probs}
    if broken:
        rec["status"] = BROKEN
        rec["broken"] = [(name, "; ".join(probs)) for name, probs in sorted(broken.items())]
        errors += [f"{name}: {'; '.join(probs)}" for name, probs in sorted(broken.items())]
    if errors:
        rec["error"] = "; ".join(e for e in ([rec["error"]] if rec["error"] else []) + errors if e)
    if rec["budget"] is None:
        rec["budget"] = "unknown"
    for k in ("sweep", "exp", "env"):
        if rec[k] is None:
            rec[k] = "unknown"
    return rec


def _config_fields(rec: dict, run_dir: Path, errors: list[str]) -> None:
    """CONFIG_COLUMNS from run_dir/config.yaml, when the run wrote one."""
    from adadex.io import read_yaml

    path = run_dir / "config.yaml"
    if not path.is_file():
        return
    try:
        cfg = read_yaml(path, ValueError, "config.yaml unreadable:") or {}
    except (ValueError, OSError) as e:
        errors.append(str(e))
        return
    for col, dotted in CONFIG_COLUMNS.items():
        v = cfg
        for part in dotted.split("."):
            v = v.get(part) if isinstance(v, dict) else None
        rec[col] = _float_or_nan(v) if col == "zeta" else (None if v is None else str(v))


def _provenance(rec: dict, data: dict) -> None:
    """Reference version, test commit and the d / h / f / s tags of one run (see the module docstring)."""
    task = data.get("env", rec.get("env"))
    rec["reference_hash"] = effective_reference_hash(data.get("reference_hash"), task)
    rec["reference"] = reference_label(data.get("reference_hash"), task, data.get("reference_version"))
    retest = data.get("retest") if isinstance(data.get("retest"), dict) else {}
    rec["test_commit"] = retest.get("commit") or data.get("git_commit")
    rec["dirty"] = str(data.get("git_commit") or "").endswith("-dirty")
    if data.get("history_independent_episodes") is True:
        rec["before_history_fix"] = False
    else:
        rec["before_history_fix"] = after_history_fix(rec["test_commit"]) is not True
    sigma = _float_or_nan(data.get("test_sigma", data.get("eval_sigma")))
    rec["fixed_pose"] = sigma == 0.0
    rec["before_start_fix"] = (sigma > 0.0 and "test_start_redraws" not in data
                               and contains_commit(rec["test_commit"], START_FIX_COMMIT) is False)
    rec["selected_on_test"] = bool(data.get("selected_on_test_case")) or (
        rec["fixed_pose"] and data.get("select") == "best_heldout")
    rec["test_cases"] = data.get("test_cases", 1 if rec["fixed_pose"] else data.get("test_episodes"))


def run_values(rows: pd.DataFrame) -> np.ndarray:
    """Each run's success value (0..1): the held rate where measured, else the lifted-at-some-step rate."""
    succ = rows["test_success_rate"].to_numpy(dtype=float)
    if "test_held_rate" not in rows.columns:
        return succ
    held = rows["test_held_rate"].to_numpy(dtype=float)
    return np.where(np.isfinite(held), held, succ)


def run_tags(rows: pd.DataFrame) -> str:
    """The provenance tags (TAG_LEGEND) that apply to any of `rows` (the runs of one cell), e.g. "d,h,f"."""
    if rows.empty:
        return ""
    out = []
    for tag, col in (("d", "dirty"), ("h", "before_history_fix"), ("f", "fixed_pose"), ("s", "selected_on_test"),
                     ("o", "before_start_fix"), ("l", "lifted_once_only")):
        if col in rows.columns and rows[col].fillna(False).astype(bool).any():
            out.append(tag)
    return ",".join(out)


def tags_legend(tag_strings) -> str:
    """Caption text explaining the provenance tags that occur in `tag_strings` ("" when none)."""
    used = sorted({t for ts in tag_strings if isinstance(ts, str) for t in ts.split(",") if t})
    if not used:
        return ""
    return "tags: " + "; ".join(f"[{t}] {TAG_LEGEND[t]}" for t in used if t in TAG_LEGEND)


def _run_dirs(folder: Path, root: Path) -> list[Path]:
    return sorted({p.parent for name in ("metrics.json", *FAILED_NAMES) for p in folder.rglob(name)
                   if p.relative_to(root).parts[0] not in NOT_TABLE_DATA})


def load_results(root: str | Path, sources: dict[str, Source] | None = None) -> Results:
    """Read the runs and selection files under `root` (sorted, so the order never depends on the file system).

    sources=None: every run except the NOT_TABLE_DATA sub-folders (a trial's own results folder, a library
    caller). With `sources` (`make tables`: TABLE_SOURCES): only the sub-folders some source declares, and in
    each only the runs at a budget one of its sources declares (a run whose budget cannot be read is kept: it
    counts as broken or failed, never silently dropped); every sub-folder and run left out is one line of
    Results.skipped with its reason."""
    root = Path(root)
    notes: list[str] = []
    skipped: list[str] = []
    if not root.is_dir():
        return Results(root=root, runs=pd.DataFrame(columns=RUN_COLUMNS), notes=[f"results directory {root} does not exist"])
    if sources is None:
        folders = [root]
    else:
        declared = {w for s in sources.values() for w in s.sweeps}
        folders = []
        for sub in sorted(p for p in root.iterdir() if p.is_dir() and not p.name.startswith(".")):
            if sub.name in declared:
                folders.append(sub)
                continue
            n = len(_run_dirs(sub, root)) if sub.name not in NOT_TABLE_DATA else \
                len({p.parent for name in ("metrics.json", *FAILED_NAMES) for p in sub.rglob(name)})
            why = _folder_reason(sub.name) if n or sub.name in NOT_TABLE_DATA else "holds no runs (artifacts), read by no table"
            skipped.append(f"{sub.as_posix()}: {why} ({n} run{'' if n == 1 else 's'} not read)")
    run_dirs = sorted({d for f in folders for d in _run_dirs(f, root)})
    records = [_run_record(d, root) for d in run_dirs]
    if sources is not None:
        kept = []
        for d, r in zip(run_dirs, records):
            folder = r["run_dir"].split("/")[0]
            why = None if r["budget"] == "unknown" else _budget_reader(sources, folder, r["budget"])
            old = None if why or r.get("status") != "ok" else _not_current(sources, folder, r)
            if why:
                skipped.append(f"{d.as_posix()}: budget {r['budget']}, {why}")
            elif old:
                skipped.append(f"{d.as_posix()}: {old}: history, not like with like with today's runs (the paper's "
                               "tables take only runs on the shipped reference, from a clean tree, after the fixes)")
            else:
                kept.append((d, r))
        run_dirs, records = [d for d, _ in kept], [r for _, r in kept]
    broken = [f"{root / r['run_dir'] / name}: {problem} (run counted as broken, not as data)"
              for r in records for name, problem in r.pop("broken", None) or []]
    for d in run_dirs:  # a curve is checked here, once, so every broken one is listed even if no figure asks for it
        for name, cols in (("curve.csv", CURVE_REQUIRED), ("episode_trace.csv", TRACE_COLUMNS)):
            if (d / name).is_file():
                err = read_numeric_csv(d / name, cols)[1]
                if err:
                    broken.append(f"{d / name}: {err} (not drawn; the run's metrics are used)")
    runs = pd.DataFrame(records, columns=RUN_COLUMNS)
    if not runs.empty:
        runs = runs.sort_values(["sweep", "exp", "env", "budget", "seed", "run_dir"], na_position="last", kind="mergesort")
        runs = runs.reset_index(drop=True)
        ok = runs["status"] == "ok"
        dup = runs[ok].duplicated(CELL_KEYS + ["seed"], keep=False).reindex(runs.index, fill_value=False)
        for i in runs.index[dup]:  # one seed found twice in one cell is data of neither: counted as failed
            r = runs.loc[i]
            notes.append(f"duplicate seed {r.seed} in {r.sweep}/{r.exp}/{r.env} (budget {r.budget}): {r.run_dir} "
                         "(counted as failed, not as data)")
            runs.loc[i, "status"] = "failed"
            runs.loc[i, "error"] = f"duplicate seed {r.seed} in its cell"
    selection: dict[str, dict] = {}
    selection_paths: dict[str, str] = {}
    for p in sorted(p for f in folders for p in f.rglob("selection.json")):
        data, err = read_json_object(p)
        rel = p.relative_to(root).as_posix()
        if err:
            broken.append(f"{p}: {err} (not used)")
            continue
        backend = str(data.get("backend") or p.parent.name)
        if backend in selection:
            notes.append(f"selection backend {backend!r} appears twice; using {selection_paths[backend]}, ignoring {rel}")
            continue
        selection[backend], selection_paths[backend] = data, rel
    return Results(root=root, runs=runs, selection=selection, selection_paths=selection_paths, notes=notes, broken=broken,
                   skipped=skipped)


# ------------------------------------------------------------------------------------------- aggregation


def check_budgets(runs: pd.DataFrame, strict: bool = False) -> list[str]:
    """Cells (sweep, exp, env) holding several budgets: raise MixedBudgetError if strict, else return notes.
    Several reference versions in one (sweep, exp, env, budget) are always split (noted)."""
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
        if "reference" in g.columns:
            for budget, gb in g.groupby("budget", sort=True):
                refs = sorted({str(r) for r in gb["reference"]})
                if len(refs) > 1:
                    notes.append(f"cell {sweep}/{exp}/{env} (budget {budget}) mixes reference versions "
                                 f"{', '.join(refs)}: split into one cell per reference")
    return notes


def _commits(values: Iterable) -> str:
    cs = sorted({str(v) for v in values if v not in (None, "") and not (isinstance(v, float) and math.isnan(v))})
    return ",".join(cs) if cs else "unknown"  # full shas, -dirty kept


def aggregate(results: Results | pd.DataFrame, strict_budget: bool = False) -> pd.DataFrame:
    """One row per cell (sweep, exp, env, budget): mean/std (percent, ddof=1) and n over ok seeds, failed and
    broken counts (runs that give no number: n_failed died or were refused, n_broken have a broken file).
    A run's value is its held rate (test_held_rate: above the target at the episode's last step) where it was
    measured, else its lifted-at-some-step rate (test_success_rate; the cell is tagged [l])."""
    runs = results.runs if isinstance(results, Results) else results
    cols = CELL_KEYS + ["mean_pct", "std_pct", "n", "seeds", "n_failed", "total_steps", "git_commit", "tags", "n_broken"]
    if runs.empty:
        return pd.DataFrame(columns=cols)
    check_budgets(runs, strict=strict_budget)
    rows = []
    for key, g in runs.groupby(CELL_KEYS, sort=True):
        ok = g[g["status"] == "ok"]
        vals = run_values(ok) * 100.0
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
                n_failed=int(((g["status"] != "ok") & (g["status"] != BROKEN)).sum()),
                total_steps=",".join(str(s) for s in steps),
                git_commit=_commits(g["git_commit"]),
                tags=run_tags(ok),
                n_broken=int((g["status"] == BROKEN).sum()),
            )
        )
    return pd.DataFrame(rows, columns=cols)


def curriculum_runs(ok: pd.DataFrame) -> pd.DataFrame:
    """Runs of the curriculum figure, chosen by their resolved config (config.yaml): the paper's
    trajectory-following reward, trained with the sigma/zeta curriculum or directly at sigma = 1, on the
    figure's sugar envs, by PPO (an edit policy's config has a curriculum too, of another method). Runs without a
    config.yaml (older runs) carry no such fields and are not chosen."""
    algo = ok["algo_name"].fillna("ppo") if "algo_name" in ok else "ppo"  # runs before algo.name existed: PPO
    return ok[ok["curriculum_mode"].isin(["curriculum", "direct"]) & (ok["reward_kind"] == "following") & (algo == "ppo")
              & ok["env"].isin(paper.CURRICULUM_ENVS)]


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
