"""Results contract (DESIGN.md section 7): results_dir/<sweep>/<exp>/<env>/seed_<k>/{metrics.json, curve.csv}.

A multirun that also sweeps other keys (`budget.total_steps=0,192`, `curriculum.zeta=0.5,0.9`) puts each
job one folder deeper, `seed_<k>/<key>=<value>[,...]/`, so two configs never share (and overwrite) one
result; metrics.json names that folder in `variant`.

Both files are written atomically. Keys / columns are a contract: extend, never rename.
"""

from __future__ import annotations

import csv
import io
import json
import math
import platform
import subprocess
from pathlib import Path
from typing import Any

from adadex.io import write_json_atomic, write_text_atomic

CURVE_COLUMNS = ("step", "success_rate", "sigma", "demo_progress", "contact_rate", "episode_return",
                 "episodes", "frames_per_s", "wall_clock_s")
METRICS_REQUIRED = ("exp", "env", "seed", "budget", "total_steps", "test_success_rate", "test_episodes",
                    "wall_clock_s", "git_commit", "machine", "versions", "config_hash")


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


def git_commit() -> str:
    root = Path(__file__).resolve().parents[2]
    try:
        sha = subprocess.run(["git", "rev-parse", "HEAD"], cwd=root, capture_output=True, text=True, timeout=10).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], cwd=root,
                               capture_output=True, text=True, timeout=10).stdout.strip()
        return (sha + ("-dirty" if dirty else "")) if sha else "unknown"
    except Exception:  # noqa: BLE001
        return "unknown"


def machine() -> dict[str, Any]:
    import os

    import torch

    info: dict[str, Any] = {"host": platform.node(), "platform": platform.platform(), "cpu": platform.processor() or platform.machine(),
                            "cpu_count": os.cpu_count()}
    if torch.cuda.is_available():
        info["gpu"] = torch.cuda.get_device_name(0)
    return info


def versions() -> dict[str, str]:
    from importlib.metadata import PackageNotFoundError, version

    out = {"python": platform.python_version()}
    for pkg in ("adadex", "torch", "torchrl", "tensordict", "mani-skill", "sapien", "hydra-core", "numpy"):
        try:
            out[pkg] = version(pkg)
        except PackageNotFoundError:
            out[pkg] = "missing"
    return out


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
                  trace: list[dict[str, Any]] | None = None) -> None:
    """metrics.json + curve.csv (+ episode_trace.csv: one evaluation episode, step by step, for the
    trajectory-following vs mapping figure). metrics.json is written last: its presence marks a whole run."""
    metrics = _clean(metrics)
    missing = [k for k in METRICS_REQUIRED if k not in metrics]
    if missing:
        raise KeyError(f"metrics missing contract keys: {missing}")
    write_text_atomic(out_dir / "curve.csv", curve_csv(rows))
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
