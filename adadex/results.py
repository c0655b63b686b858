"""Results contract (DESIGN.md section 7): results_dir/<sweep>/<exp>/<env>/seed_<k>/{metrics.json, curve.csv}.

A multirun that also sweeps other keys (`budget.total_steps=0,192`, `curriculum.zeta=0.5,0.9`) puts each
job one folder deeper, `seed_<k>/<key>=<value>[,...]/`, so two configs never share (and overwrite) one
result; metrics.json names that folder in `variant`.

Both files are written atomically, and the resolved config of the run goes beside them (config.yaml).
Keys / columns are a contract: extend, never rename.

Provenance (DESIGN.md section 7; adadex.provenance): `git_commit` is the full sha, with `-dirty` when tracked files differ from
it; `reference_hash` is the content hash of the robot reference the env used (RobotReference.content_hash),
so a table can tell reference versions apart. A run whose results could be committed (results_dir inside
the repository and not git-ignored) is refused on a dirty tree unless `allow_dirty=true`
(`dirty_tree_refusal`); the metrics of an allowed one say `allow_dirty: true` and tables label it.
"""

from __future__ import annotations

import csv
import io
import json
import math
from pathlib import Path
from typing import Any

from adadex.io import write_json_atomic, write_text_atomic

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
    metrics.json is written last: its presence marks a whole run."""
    metrics = _clean(metrics)
    missing = [k for k in METRICS_REQUIRED if k not in metrics]
    if missing:
        raise KeyError(f"metrics missing contract keys: {missing}")
    if config is not None:
        write_text_atomic(out_dir / CONFIG_NAME, config)
    write_text_atomic(out_dir / "curve.csv", curve_csv(rows))
    for name, obj in (artifacts or {}).items():
        obj.save(out_dir / name)
    if trace:
        write_text_atomic(out_dir / "episode_trace.csv", curve_csv(trace, TRACE_COLUMNS))
    write_json_atomic(out_dir / "metrics.json", metrics)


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
