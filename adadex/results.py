"""Results contract (DESIGN.md section 7): results_dir/<sweep>/<exp>/<env>/seed_<k>/{metrics.json, curve.csv}.

A multirun that also sweeps other keys (`budget.total_steps=0,192`, `curriculum.zeta=0.5,0.9`) puts each
job one folder deeper, `seed_<k>/<key>=<value>[,...]/`, so two configs never share (and overwrite) one
result; metrics.json names that folder in `variant`.

The folder is written as one unit: the whole set goes to a temporary sibling folder that then replaces
it (two renames), so a kill leaves the old set or the new one, never a mix; `claim_result_dir` locks the
folder for a run, cleans what a killed write left, and refuses a result of another config (one result per
config: `overwrite=true` replaces it). The resolved config of the run goes beside them (config.yaml).
Keys / columns are a contract: extend, never rename.

Provenance (DESIGN.md section 7; adadex.provenance): `git_commit` is the full sha, with `-dirty` when tracked files differ from
it; `reference_hash` is the content hash of the robot reference the env used (RobotReference.content_hash),
so a table can tell reference versions apart. A run whose results could be committed (results_dir inside
the repository and not git-ignored) is refused on a dirty tree unless `allow_dirty=true`
(`dirty_tree_refusal`); the metrics of an allowed one say `allow_dirty: true` and tables label it.
"""

from __future__ import annotations

import csv
import glob
import io
import json
import math
import os
import re
import shutil
import tempfile
from pathlib import Path
from typing import Any

from adadex.io import exclusive_lock, write_json_atomic, write_text_atomic

CURVE_COLUMNS = ("step", "success_rate", "sigma", "demo_progress", "contact_rate", "episode_return",
                 "episodes", "frames_per_s", "wall_clock_s")
METRICS_REQUIRED = ("exp", "env", "seed", "budget", "total_steps", "test_success_rate", "test_episodes",
                    "wall_clock_s", "git_commit", "machine", "versions", "config_hash", "reference_hash")
CONFIG_NAME = "config.yaml"  # the resolved config, beside metrics.json


def result_dir(results_dir: str | Path, sweep: str, exp: str, env: str, seed: int, variant: str | None = None) -> Path:
    """The run's result folder; refuses (ValueError) any that would leave results_dir."""
    root = Path(results_dir)
    d = root / sweep / exp / env / f"seed_{seed}"
    if variant:
        d = d / variant
    try:
        d.resolve().relative_to(root.resolve())
    except ValueError:
        raise ValueError(f"result folder {d} is outside results_dir {root}") from None
    if any(p in ("..", ".", "") for p in d.relative_to(root).parts):
        raise ValueError(f"result folder {d} has a '.' or '..' part")
    return d


TRACE_COLUMNS = ("step", "fingertip_dist_pregrasp", "obj_height")


def curve_csv(rows: list[dict[str, Any]], columns: tuple[str, ...] = CURVE_COLUMNS) -> str:
    cols = list(columns)
    for r in rows:
        for k in r:
            if k not in cols:
                cols.append(k)
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=cols, extrasaction="ignore", lineterminator="\n")
    w.writeheader()
    for r in rows:
        w.writerow({k: r.get(k, "") for k in cols})
    return buf.getvalue()


def _clean(v: Any) -> Any:
    """NaN / inf -> None so metrics.json stays strict JSON."""
    if isinstance(v, float) and not math.isfinite(v):
        return None
    if isinstance(v, dict):
        return {k: _clean(x) for k, x in v.items()}
    return v


def write_results(out_dir: Path, metrics: dict[str, Any], rows: list[dict[str, Any]],
                  trace: list[dict[str, Any]] | None = None, config: str | None = None,
                  artifacts: dict[str, Any] | None = None) -> None:
    """metrics.json + curve.csv (+ episode_trace.csv: one evaluation episode, step by step, for the
    trajectory-following vs mapping figure; + config.yaml: the resolved config, YAML text; + artifacts:
    file name -> an object with an atomic `save(path)`, e.g. an edit search's edited reference).
    The set replaces the folder's files as one unit (`_swap_in`); metrics.json marks a whole set."""
    metrics = _clean(metrics)
    missing = [k for k in METRICS_REQUIRED if k not in metrics]
    if missing:
        raise KeyError(f"metrics missing contract keys: {missing}")
    out_dir = Path(out_dir)
    out_dir.parent.mkdir(parents=True, exist_ok=True)
    staging = Path(tempfile.mkdtemp(prefix=f".{out_dir.name}.new-", dir=out_dir.parent))
    try:
        if config is not None:
            write_text_atomic(staging / CONFIG_NAME, config)
        write_text_atomic(staging / "curve.csv", curve_csv(rows))
        for name, obj in (artifacts or {}).items():
            obj.save(staging / name)
        if trace:
            write_text_atomic(staging / "episode_trace.csv", curve_csv(trace, TRACE_COLUMNS))
        write_json_atomic(staging / "metrics.json", metrics)  # last: a staging folder without it is partial
        _swap_in(staging, out_dir)
    finally:
        if staging.exists():
            shutil.rmtree(staging, ignore_errors=True)


def _swap_in(staging: Path, out_dir: Path) -> None:
    """Replace out_dir by the complete set in `staging`: rename the old folder aside, rename the new one in,
    then move back what was not part of the old set (variant sub-folders of a multirun) and drop the rest.
    A kill at any point is repaired by `clean_leftovers` to the old or the new set."""
    if not out_dir.exists():
        os.replace(staging, out_dir)
        return
    old = Path(tempfile.mkdtemp(prefix=f".{out_dir.name}.old-", dir=out_dir.parent))
    os.replace(out_dir, old)  # onto the empty folder mkdtemp made
    os.replace(staging, out_dir)
    _merge_old(old, out_dir)


def _merge_old(old: Path, out_dir: Path) -> None:
    """Move the sub-folders of a replaced set (results of other variants) into out_dir, then delete it."""
    for child in old.iterdir():
        if child.is_dir() and not child.is_symlink() and not (out_dir / child.name).exists():
            os.replace(child, out_dir / child.name)
    shutil.rmtree(old, ignore_errors=True)


# a temp file of adadex.io.atomic_path: .<name>.<8 random chars><suffix>
_ATOMIC_TMP = re.compile(r"^\.(?P<name>.+)\.[a-z0-9_]{8}(?P<suffix>\.[^.]*)?$")


def clean_leftovers(out_dir: Path) -> list[Path]:
    """Repair what a killed results write left (call it holding the folder's lock): a swap cut between its
    two renames is finished (new set complete: it has metrics.json) or undone; staging and replaced folders
    beside out_dir and atomic-write temp files inside it are deleted. Returns what was removed."""
    out_dir = Path(out_dir)
    parent = out_dir.parent
    if not parent.is_dir():
        return []
    news = sorted(parent.glob(f".{glob.escape(out_dir.name)}.new-*"))
    olds = sorted(parent.glob(f".{glob.escape(out_dir.name)}.old-*"))
    if not out_dir.exists() and olds:
        complete = [n for n in news if (n / "metrics.json").is_file()]
        if complete:
            os.replace(complete[-1], out_dir)
            news.remove(complete[-1])
        else:
            os.replace(olds[-1], out_dir)
            olds.pop()
    removed = []
    for old in olds:
        if out_dir.is_dir():
            _merge_old(old, out_dir)
        else:
            shutil.rmtree(old, ignore_errors=True)
        removed.append(old)
    for new in news:
        shutil.rmtree(new, ignore_errors=True)
        removed.append(new)
    if out_dir.is_dir():
        for f in out_dir.iterdir():
            m = _ATOMIC_TMP.match(f.name)
            if f.is_file() and m and (m["suffix"] or "") == Path(m["name"]).suffix:
                f.unlink(missing_ok=True)
                removed.append(f)
    return removed


class ResultFolderBusy(RuntimeError):
    pass


def result_conflict(out_dir: Path, key: str, value: str) -> str | None:
    """Why out_dir may not take this run's result: it holds a completed result whose `key` (config_hash for
    a training run) differs from `value`. A failed or unreadable result, or one without the key, is no claim."""
    try:
        held = json.loads((Path(out_dir) / "metrics.json").read_text())
    except (OSError, ValueError):
        return None
    if not isinstance(held, dict) or held.get("status", "ok") != "ok" or held.get(key) in (None, value):
        return None
    return (f"{out_dir} holds the result of another config ({key} {held.get(key)}, this run {value}): "
            "give this run its own sweep_name=..., or pass overwrite=true to replace that result")


def claim_result_dir(out_dir: Path, key: str, value: str, overwrite: bool = False):
    """Lock out_dir's results for this process (a second run into the same folder at the same time is
    refused: ResultFolderBusy), repair a killed write there, and refuse (ValueError) a folder holding another
    config's result unless `overwrite`. Returns the lock: close it (release_result_dir) when done."""
    out_dir = Path(out_dir)
    f = exclusive_lock(out_dir.parent / f".{out_dir.name}.lock", lambda: ResultFolderBusy(
        f"results folder {out_dir} is being written by another run; wait for it or give this one its own "
        "sweep_name=..."))
    try:
        clean_leftovers(out_dir)
        why = None if overwrite else result_conflict(out_dir, key, value)
    except BaseException:
        release_result_dir(f)
        raise
    if why:
        release_result_dir(f)
        raise ValueError(why)
    return f


def release_result_dir(lock) -> None:
    """Drop the lock of claim_result_dir and its file (a results folder keeps no lock files)."""
    if lock is None:
        return
    try:
        Path(lock.name).unlink(missing_ok=True)
    finally:
        lock.close()


def write_failure(out_dir: Path, metrics: dict[str, Any]) -> Path:
    """Record a failed run. A previous good metrics.json is kept; the failure goes to failed.json."""
    target = out_dir / "metrics.json"
    if target.exists():
        try:
            if json.loads(target.read_text()).get("status") == "ok":
                target = out_dir / "failed.json"
        except (OSError, ValueError):
            pass
    write_json_atomic(target, _clean(metrics))
    return target


def retest_history(m: dict[str, Any], keys) -> dict[str, Any]:
    """The history part of a re-test record for a result's metrics `m` about to be overwritten in `keys`:
    "previous" (their values now), "original" (the run's own, kept across re-tests) and "earlier" (the records
    of the re-tests before this one, without their own history)."""
    old = m.get("retest") or {}
    earlier = list(old.get("earlier", []))
    if old:
        earlier.append({k: v for k, v in old.items() if k not in ("original", "earlier")})
    return {"previous": {k: m.get(k) for k in keys}, "original": old.get("original", {k: m.get(k) for k in keys}),
            "earlier": earlier}
