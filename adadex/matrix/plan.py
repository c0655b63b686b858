"""The matrix's plan: the cells of the tables' sweeps at one budget, each present, missing or stale (and why), with
the time the missing ones take on this machine (adadex.matrix: the whole story)."""

from __future__ import annotations

import copy
import json
import re
import subprocess
import sys
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path

from omegaconf import DictConfig, OmegaConf

from adadex.config import RunConfig, register_configs
from adadex.preflight import config_groups
from adadex.provenance import REPO_ROOT, repo_relative
from adadex.run_config import step_plan
from adadex.run_identity import CONF_DIR, _hashed_container, container_hash, run_key

DEFAULT_TABLES = ("main_table", "ablation_table", "curriculum_figure")
GRID_KEYS = ("+exp", "env", "seed")
LOG_DIR = "matrix_logs"  # under runs_dir (git-ignored): one log per cell, appended per sitting
# Project choices (the paper gives none of these):
ORDER = "seed-major"  # within a table: every (exp, env) at seed 0, then at seed 1, ... (a cut sitting leaves whole seeds)


class MatrixError(ValueError):
    """Bad input to make matrix (one line)."""


# ------------------------------------------------------------------------------------------------ the plan
@dataclass
class Cell:
    table: str  # the sweep file, conf/sweep/<table>.yaml
    sweep: str  # its sweep_name: results/<sweep>/<exp>/<env>/seed_<k>/
    exp: str
    env: str
    seed: int
    overrides: list[str]  # run.py's command line for this cell
    config_hash: str
    steps: int  # the step plan's total steps
    pace_key: str
    algo: str
    checkpoint_every: int
    run_dir: Path
    state: str = "missing"  # present | missing | stale
    reasons: list[str] = field(default_factory=list)
    done_steps: int = 0  # held by a resumable checkpoint of this config
    resume: bool = True  # False: a checkpoint that is not this cell's run now is there: start over
    overwrite: bool = False  # a stale result is replaced
    blocked: str | None = None  # why this cell is not run (an uncommitted stale result)

    @property
    def name(self) -> str:
        return f"{self.sweep}/{self.exp}/{self.env}/seed_{self.seed}"

    @property
    def remaining(self) -> int:
        return max(0, self.steps - self.done_steps)

    def command(self) -> list[str]:
        extra = [] if self.resume else ["resume=false"]
        extra += ["overwrite=true"] if self.overwrite else []
        return [sys.executable, str(REPO_ROOT / "run.py"), *self.overrides, *extra]


@dataclass
class Plan:
    budget: str
    tables: list[str]
    cells: list[Cell]  # in run order
    results_dir: Path
    runs_dir: Path
    paces: dict[str, float]

    @property
    def todo(self) -> list[Cell]:
        return [c for c in self.cells if c.state != "present" and not c.blocked]

    def pace(self, cell: Cell) -> tuple[float | None, str]:
        """(frames/s, source) for `cell`: its own kind's measured pace, else (project choice) the mean of the
        paces measured for the same algorithm, sub-env count and batch on other envs; None when neither."""
        if cell.pace_key in self.paces:
            return self.paces[cell.pace_key], "measured"
        algo, _env, rest = cell.pace_key.split("/", 2)
        alike = [v for k, v in self.paces.items() if k.startswith(f"{algo}/") and k.split("/", 2)[2] == rest]
        if alike:
            return sum(alike) / len(alike), "other envs"
        return None, "unknown"

    def seconds(self, cell: Cell) -> float | None:
        fps = self.pace(cell)[0]
        return cell.remaining / fps if fps else None


def parse_list(text: str | None) -> list[str]:
    """`a,b c` -> ["a", "b", "c"] (commas or spaces, as make passes them)."""
    return [t for t in re.split(r"[,\s]+", text or "") if t]


def _sweep_values(key: str, value) -> list[str]:
    """The values of one sweeper param, by Hydra's own override grammar (a,b / range() / a single value)."""
    from hydra.core.override_parser.overrides_parser import OverridesParser

    o = OverridesParser.create().parse_overrides([f"{key}={value}"])[0]
    return list(o.sweep_string_iterator()) if o.is_sweep_override() else [o.get_value_element_as_str()]


@contextmanager
def _hydra() -> Iterator[None]:
    """Hydra initialised on conf/ for compose() (a caller's own context, e.g. a test's, is used as it is)."""
    from hydra import initialize_config_dir
    from hydra.core.global_hydra import GlobalHydra

    register_configs()
    if GlobalHydra.instance().is_initialized():
        yield
        return
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        yield
    GlobalHydra.instance().clear()


def _compose(overrides: list[str], hydra: bool = False) -> DictConfig:
    from hydra import compose

    try:
        return compose("config", overrides=overrides, return_hydra_config=hydra)
    except Exception as e:  # noqa: BLE001 - Hydra's compose errors: one line
        msg = str(e).strip().splitlines()
        raise MatrixError(f"cannot compose {' '.join(overrides)}: {msg[0] if msg else type(e).__name__}") from None


def table_grid(table: str, budget: str) -> tuple[str, dict[str, list[str]]]:
    """(sweep_name, {"+exp": [...], "env": [...], "seed": [...]}) of conf/sweep/<table>.yaml."""
    cfg = _compose([f"+sweep={table}", f"budget={budget}"], hydra=True)
    params = OmegaConf.to_container(OmegaConf.select(cfg, "hydra.sweeper.params", default=None) or {}, resolve=False)
    grid = {str(k): _sweep_values(str(k), v) for k, v in params.items()}
    if set(grid) != set(GRID_KEYS):
        raise MatrixError(f"table {table}: its grid sweeps {', '.join(sorted(grid)) or 'nothing'}; make matrix fills "
                          f"grids of {', '.join(GRID_KEYS)} only")
    return str(cfg.sweep_name), grid


def _flat(d, prefix: str = "") -> dict[str, object]:
    out: dict[str, object] = {}
    if isinstance(d, dict):
        for k, v in d.items():
            out.update(_flat(v, f"{prefix}{k}."))
    else:
        out[prefix[:-1]] = d
    return out


def config_diff(old: dict | None, new: dict, limit: int = 3) -> str:
    """`algo.gamma 0.99 -> 0.8, ...` over the hashed keys of the new config (adadex.config's hash keys)."""
    if not isinstance(old, dict):
        return ""
    a, b = _flat(old), _flat(new)
    keys = [k for k in sorted(set(a) | set(b)) if k.split(".")[0] in new and a.get(k, "?") != b.get(k, "?")]
    shown = [f"{k} {a.get(k, '(absent)')} -> {b.get(k, '(absent)')}" for k in keys[:limit]]
    more = f", +{len(keys) - limit} more" if len(keys) > limit else ""
    return ", ".join(shown) + more


def stale_reasons(metrics: dict, *, budget: str, config_hash: str, reference_hash: str | None,
                  reference_version, training_version: int, task: str | None = None,
                  old_config: dict | None = None, new_config: dict | None = None) -> list[str]:
    """Why a present result (its metrics.json `metrics`) is not the cell's result now; [] when it is current."""
    from adadex.analysis.reference_labels import effective_reference_hash, reference_label

    out = []
    held = metrics.get("budget")
    held = held.get("name") if isinstance(held, dict) else held
    if str(held) != str(budget):
        out.append(f"budget {held}, this matrix {budget}")
    if metrics.get("config_hash") != config_hash:
        diff = config_diff(old_config, new_config) if new_config is not None else ""
        out.append(f"config {metrics.get('config_hash')}, now {config_hash}" + (f" ({diff})" if diff else ""))
    task = task or metrics.get("env")
    old_ref = effective_reference_hash(metrics.get("reference_hash"), task)
    if reference_hash is not None and old_ref != reference_hash:
        old_label = reference_label(metrics.get("reference_hash"), task, metrics.get("reference_version"))
        new_label = reference_label(reference_hash, task, reference_version)
        out.append(f"reference {old_label} ({str(old_ref)[:8]}), now {new_label} ({reference_hash[:8]})")
    elif reference_version is not None and metrics.get("reference_version") not in (None, reference_version):
        out.append(f"reference version {metrics.get('reference_version')}, now {reference_version}")
    held_tv = metrics.get("training_version")
    if held_tv != training_version:
        why = " (recorded before training_version existed)" if held_tv is None else ""
        out.append(f"training version {0 if held_tv is None else held_tv}{why}, now {training_version}")
    return out


def _read_yaml_dict(path: Path) -> dict | None:
    from adadex.io import read_yaml

    try:
        d = read_yaml(path, ValueError, "config.yaml")
    except (ValueError, OSError):
        return None
    return d if isinstance(d, dict) else None


def _uncommitted(results_dir: Path) -> set[str]:
    """`<sweep>/<exp>/<env>/seed_<k>` folders under results_dir with changes git has not committed (inside the
    repository only; elsewhere nothing is committed, so nothing is protected)."""
    try:
        results_dir.resolve().relative_to(REPO_ROOT.resolve())
    except ValueError:
        return set()
    try:
        r = subprocess.run(["git", "status", "--porcelain", "--untracked-files=all", "--", str(results_dir.resolve())],
                           cwd=REPO_ROOT, capture_output=True, text=True, timeout=60)
    except Exception:  # noqa: BLE001 - no git: nothing to protect
        return set()
    out = set()
    for line in r.stdout.splitlines():
        path = (REPO_ROOT / line[3:].strip().strip('"').split(" -> ")[-1]).resolve()
        try:
            parts = path.relative_to(results_dir.resolve()).parts
        except ValueError:
            continue
        if len(parts) >= 4:
            out.add("/".join(parts[:4]))
    return out


def _checkpoint(path: Path) -> dict | None:
    """step / total / hashes of a PPO checkpoint, or {"unreadable": why}; None when there is none."""
    if not path.is_file():
        return None
    try:
        from adadex.rl.checkpoint import load_checkpoint

        st = load_checkpoint(path)
        return {"step": int(st["global_step"]), "total": int(st["total_steps"]), "config_hash": st.get("config_hash"),
                "reference_hash": st.get("reference_hash")}
    except Exception as e:  # noqa: BLE001 - a truncated or foreign file: the cell starts over
        return {"unreadable": f"{type(e).__name__}"}


def load_paces(runs_dir: Path) -> dict[str, float]:
    from adadex.train import PACE_FILE

    try:
        d = json.loads((runs_dir / PACE_FILE).read_text())
    except (OSError, ValueError):
        return {}
    return {str(k): float(v) for k, v in d.items() if isinstance(v, (int, float)) and v > 0} if isinstance(d, dict) else {}


def build_plan(tables: list[str], budget: str, results_dir: str | Path | None = None, runs_dir: str | Path | None = None,
               envs: list[str] | None = None, exps: list[str] | None = None, seeds: list[str] | None = None) -> Plan:
    """The cells of `tables` at `budget` (filtered by envs / exps / seeds), each present, missing or stale."""
    from adadex.analysis.aggregate import load_results
    from adadex.train import _pace_key, reference_info

    groups = config_groups()
    known_tables = groups.get("sweep", [])
    for t in tables:
        if t not in known_tables:
            raise MatrixError(f"unknown table {t!r}; known: {', '.join(known_tables)}")
    if budget not in groups.get("budget", []):
        raise MatrixError(f"unknown budget {budget!r}; known: {', '.join(groups.get('budget', []))}")
    if not tables:
        raise MatrixError("no table given (TABLES=main_table,ablation_table,curriculum_figure)")
    seed_filter = None
    if seeds:
        bad = [s for s in seeds if not re.fullmatch(r"\d+", s)]
        if bad:
            raise MatrixError(f"SEEDS must be whole numbers >= 0, got {', '.join(bad)}")
        seed_filter = {int(s) for s in seeds}
    # paths given here are made absolute: the runs start in the repository root (run.py's own defaults are relative
    # to it); they are outside the config hash
    placed = [f"{k}={Path(v).resolve()}" for k, v in (("results_dir", results_dir), ("runs_dir", runs_dir)) if v is not None]
    found: list[tuple[Cell, DictConfig, dict]] = []
    with _hydra():
        grids = {t: table_grid(t, budget) for t in tables}
        all_envs = {e for _, g in grids.values() for e in g["env"]}
        all_exps = {e for _, g in grids.values() for e in g["+exp"]}
        all_seeds = {int(s) for _, g in grids.values() for s in g["seed"]}
        for name, values, known in (("env", envs, all_envs), ("exp", exps, all_exps)):
            bad = [v for v in values or [] if v not in known]
            if bad:
                raise MatrixError(f"unknown {name} {', '.join(bad)} (not in the grid of {', '.join(tables)}; "
                                  f"its {name}s: {', '.join(sorted(known))})")
        if seed_filter is not None and not seed_filter & all_seeds:
            raise MatrixError(f"SEEDS {', '.join(seeds or [])} are in no grid of {', '.join(tables)} (its seeds: "
                              f"{', '.join(str(s) for s in sorted(all_seeds))})")
        refs: dict[tuple, dict] = {}
        first: DictConfig | None = None  # a composed cell: where run.py puts results and runs by default
        for table, (sweep, grid) in grids.items():
            pairs = [(x, e) for x in grid["+exp"] for e in grid["env"]
                     if (not exps or x in exps) and (not envs or e in envs)]
            seeds_here = [int(s) for s in grid["seed"] if seed_filter is None or int(s) in seed_filter]
            composed = {(exp, env): _compose([f"+exp={exp}", f"env={env}", "seed=0", f"+sweep={table}",
                                              f"budget={budget}", *placed]) for exp, env in pairs}
            if first is None:
                first = next(iter(composed.values()), None)
            per_pair = {pair: _seed_configs(cfg, seeds_here) for pair, cfg in composed.items()}
            for seed in seeds_here:  # ORDER: seed-major
                for exp, env in pairs:
                    cfg = composed[exp, env]
                    container, h, run_dir = per_pair[exp, env][seed]
                    plan = step_plan(cfg)  # the step plan and the pace's kind do not depend on the seed
                    overrides = [f"+exp={exp}", f"env={env}", f"seed={seed}", f"+sweep={table}", f"budget={budget}",
                                 *placed, "logger.progress_bar=false"]
                    cell = Cell(table=table, sweep=sweep, exp=exp, env=env, seed=seed, overrides=overrides,
                                config_hash=h, steps=plan.total_steps, pace_key=_pace_key(cfg), algo=str(cfg.algo.name),
                                checkpoint_every=int(cfg.budget.checkpoint_every), run_dir=run_dir)
                    key = (str(cfg.env.task), str(OmegaConf.select(cfg, "env.reference", default=None)),
                           str(OmegaConf.select(cfg, "env.maniskill_id", default=None)))
                    if key not in refs:
                        refs[key] = reference_info(cfg)
                    found.append((cell, container, refs[key], str(cfg.env.task)))
        # where the runs write: the composed folders (results/ for a table sweep, runs/), as run.py resolves them
        results_root = _in_repo(first.results_dir if first is not None else (results_dir or "results"))
        runs_root = _in_repo(first.runs_dir if first is not None else (runs_dir or "runs"))
    uncommitted = _uncommitted(results_root)
    by_sweep: dict[str, dict[str, dict]] = {}
    for sweep in sorted({f[0].sweep for f in found}):
        res = load_results(results_root / sweep)
        by_sweep[sweep] = {str(r["run_dir"]): r for r in res.runs.to_dict("records")}
    for c, container, ref, task in found:
        _classify(c, container, ref, task, by_sweep[c.sweep].get(f"{c.exp}/{c.env}/seed_{c.seed}"),
                  results_root / c.sweep / c.exp / c.env / f"seed_{c.seed}", budget, uncommitted)
    cells = [f[0] for f in found]
    return Plan(budget=budget, tables=list(tables), cells=cells, results_dir=results_root, runs_dir=runs_root,
                paces=load_paces(runs_root))


def _in_repo(path) -> Path:
    """A run's folder as run.py sees it: relative paths are relative to the repository root (its cwd)."""
    p = Path(str(path))
    return p if p.is_absolute() else REPO_ROOT / p


def _seed_configs(cfg: DictConfig, seeds: list[int]) -> dict[int, tuple[dict, str, Path]]:
    """{seed: (hashed container, config hash, run dir)} of `cfg` (composed at seed 0) at each seed. The seed is a
    value (no config group depends on it), so the config at seed k is `cfg` with seed=k; where nothing else in the
    hashed config depends on it (checked at seed 1), the container is the seed-0 one with seed=k (the hash is the
    same function of the same container, without composing or resolving again)."""
    def at(seed: int) -> DictConfig:
        c = copy.deepcopy(cfg)
        c.seed = seed
        return c

    base = _hashed_container(at(0))
    exact = _hashed_container(at(1)) == {**base, "seed": 1}
    default_dir = OmegaConf.to_container(cfg, resolve=False).get("run_dir") == RunConfig.run_dir
    out = {}
    for seed in seeds:
        c = None if exact and default_dir else at(seed)
        d = {**base, "seed": seed} if exact else _hashed_container(c)
        h = container_hash(d)
        if default_dir:  # RunConfig.run_dir, its parts known: no resolve (which would hash the config again)
            run_dir = (_in_repo(cfg.runs_dir) / str(cfg.sweep_name) / str(cfg.exp_name) / str(cfg.env.name) /
                       f"seed_{seed}" / run_key(cfg, h))
        else:
            run_dir = _in_repo(c.run_dir)
        out[seed] = (d, h, run_dir)
    return out


def _classify(c: Cell, container: dict, ref: dict, task: str, rec: dict | None, folder: Path, budget: str,
              uncommitted: set[str]) -> None:
    """Set c.state / reasons (present, missing, stale) from the tables' record of its folder `rec`, and how it
    starts (resume from a checkpoint of its config, or over; overwrite a stale result)."""
    from adadex.run_identity import TRAINING_VERSION

    held_hash = None
    if rec is None:
        c.state, c.reasons = "missing", ["no result"]
    elif rec["status"] != "ok":  # failed, broken or a duplicate seed: no number in the tables
        err = str(rec.get("error") or rec["status"]).splitlines()[0][:200]
        c.state, c.reasons = "missing", [f"{'broken' if rec['status'] == 'broken' else 'failed'}: {err}"]
    else:
        try:
            metrics = json.loads((folder / "metrics.json").read_text())
        except (OSError, ValueError):
            metrics = {}
        held_hash = metrics.get("config_hash")
        why = stale_reasons(metrics, budget=budget, config_hash=c.config_hash, reference_hash=ref.get("reference_hash"),
                            reference_version=ref.get("reference_version"), training_version=TRAINING_VERSION,
                            task=task, old_config=_read_yaml_dict(folder / "config.yaml"), new_config=container)
        c.state, c.reasons = ("stale", why) if why else ("present", [])
        if why:
            c.overwrite = True
            if f"{c.sweep}/{c.exp}/{c.env}/seed_{c.seed}" in uncommitted:
                c.blocked = f"its stale result in {folder} is not committed: commit it (or move it away) first"
    if c.state == "present":
        return
    ck = _checkpoint(c.run_dir / "checkpoint.pt")
    if ck is None:
        return
    if "unreadable" in ck:
        c.resume, note = False, f"checkpoint unreadable ({ck['unreadable']}): starts over"
    elif ck["reference_hash"] not in (None, ref.get("reference_hash")) or ck["config_hash"] != c.config_hash:
        c.resume, note = False, "its checkpoint is of another reference or config: starts over"
    elif c.state == "stale" and held_hash == c.config_hash and ck["step"] >= ck["total"]:
        c.resume, note = False, "its finished checkpoint is the stale run's: starts over"
    else:
        c.done_steps, note = min(ck["step"], c.steps), f"resumes at {ck['step']:,} steps"
    c.reasons.append(note)


# ------------------------------------------------------------------------------------------------ printing
def duration(s: float | None) -> str:
    if s is None:
        return "unknown"
    return f"{s / 3600:.1f} h" if s >= 5400 else f"{s / 60:.0f} min" if s >= 90 else f"{s:.0f} s"


def estimate_line(plan: Plan, cells: list[Cell], jobs: int) -> str:
    """Machine-hours of `cells` from measured throughput, or what is unknown."""
    known = [(c, plan.seconds(c)) for c in cells]
    secs = [s for _, s in known if s is not None]
    unknown = sum(s is None for _, s in known)
    steps = sum(c.remaining for c in cells)
    if not cells:
        return "nothing to run"
    src = {plan.pace(c)[1] for c, s in known if s is not None}
    head = f"{steps:,} steps"
    if not secs:
        return (f"{head}; time unknown: no pace measured on this machine yet ({repo_relative(plan.runs_dir)}/"
                ".frames_per_s.json gets one from each finished run)")
    total = sum(secs)
    tail = f"; {unknown} cells unknown (no pace of their kind measured yet)" if unknown else ""
    other = " (some from other envs' pace)" if "other envs" in src else ""
    return (f"{head}; {duration(total)} of run time at the measured pace{other}, so about "
            f"{total / 3600 / max(1, jobs):.2f} machine-hours of wall clock with JOBS={jobs} runs at once{tail}")


def format_plan(plan: Plan, jobs: int, cells: bool = True) -> list[str]:
    lines = [f"[matrix] budget {plan.budget}; tables {', '.join(plan.tables)}; results {repo_relative(plan.results_dir)}/, "
             f"runs {repo_relative(plan.runs_dir)}/; cells in run order ({ORDER})"]
    for table in plan.tables:
        tc = [c for c in plan.cells if c.table == table]
        n = {s: sum(c.state == s for c in tc) for s in ("present", "missing", "stale")}
        todo = [c for c in tc if c.state != "present" and not c.blocked]
        blocked = sum(bool(c.blocked) for c in tc)
        where = repo_relative(plan.results_dir / (tc[0].sweep if tc else table))
        lines.append(f"{table} ({where}): {len(tc)} cells, {n['present']} present, {n['missing']} missing, "
                     f"{n['stale']} stale{f', {blocked} not runnable' if blocked else ''}; to run: "
                     f"{estimate_line(plan, todo, jobs)}")
        if cells:
            for c in tc:
                if c.state == "present":
                    continue
                why = "; ".join(c.reasons) + (f"; NOT RUN: {c.blocked}" if c.blocked else "")
                lines.append(f"  {c.state:<7} {c.name}  {c.remaining:,} steps, {duration(plan.seconds(c))}: {why}")
    todo = plan.todo
    n = {s: sum(c.state == s for c in plan.cells) for s in ("present", "missing", "stale")}
    lines.append(f"total: {len(plan.cells)} cells, {n['present']} present, {n['missing']} missing, {n['stale']} stale; "
                 f"to run: {len(todo)} cells, {estimate_line(plan, todo, jobs)}")
    if plan.paces:
        lines.append(f"estimate source: frames/s of the last finished run of each kind here ({repo_relative(plan.runs_dir)}/"
                     ".frames_per_s.json, as run.py's [run] budget line)")
    return lines
