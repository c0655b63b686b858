"""A run's curves, read for the tables and figures: curve.csv (or its TensorBoard events), the test curve and the
first test episode's trace; a truncated or corrupt file is never drawn (read_numeric_csv names the problem)."""

from __future__ import annotations

import csv
import io
import json
import math
from collections.abc import Iterable
from pathlib import Path

import numpy as np
import pandas as pd

from adadex.results import TRACE_COLUMNS

CURVE_COLUMNS = ("step", "success_rate", "sigma", "demo_progress", "contact_rate")
TB_TAG_PREFIX = "curve/"
# The columns a curve.csv must have to be read at all (every reader of a curve needs both; a budget probe's curve
# has only these); the other contract columns (CURVE_COLUMNS) are drawn where present.
CURVE_REQUIRED = ("step", "success_rate")
CURVE_RATE_COLUMNS = ("success_rate", "contact_rate")  # fractions: a value outside 0..1 is a corrupt file


def read_json_object(path: Path) -> tuple[dict | None, str | None]:
    """A JSON object file's content and None, or None and the one-line reason it is unreadable."""
    try:
        data = json.loads(path.read_text())
    except (OSError, ValueError) as e:
        return None, f"unreadable: {type(e).__name__}: {e}".splitlines()[0]
    if not isinstance(data, dict):
        return None, "unreadable: not a JSON object"
    return data, None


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


def read_numeric_csv(path: Path, required: Iterable[str]) -> tuple[pd.DataFrame | None, str | None]:
    """(frame, None) for a whole numeric CSV (curve.csv, episode_trace.csv); (None, problem) for a truncated or
    corrupt one, never a partial frame: no header, a required column missing, a row with another field count
    or without its line end (a cut file), a non-empty cell that is not a finite number, an empty `step`, or
    a rate (CURVE_RATE_COLUMNS) outside 0..1. Empty cells are allowed: a column not logged at that step."""
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as e:
        return None, f"unreadable: {type(e).__name__}: {e}".splitlines()[0]
    rows = list(csv.reader(io.StringIO(text)))
    if not rows or not rows[0]:
        return None, "empty file (no header)"
    header = rows[0]
    missing = [c for c in required if c not in header]
    if missing:
        return None, f"missing column(s) {', '.join(missing)}"
    if not text.endswith("\n"):
        return None, f"line {len(rows)} has no line end (file cut short)"
    for i, row in enumerate(rows[1:], start=2):
        if not row:
            continue
        if len(row) != len(header):
            return None, f"line {i} has {len(row)} fields, the header {len(header)}"
        for col, cell in zip(header, row):
            if cell == "" and col != "step":
                continue
            try:
                v = float(cell)
            except ValueError:
                v = math.nan
            if not math.isfinite(v):
                return None, f"line {i}, column {col}: {cell!r} is not a finite number"
            if col in CURVE_RATE_COLUMNS and not 0.0 <= v <= 1.0:
                return None, f"line {i}, column {col}: {v:g} outside 0..1"
    return pd.read_csv(io.StringIO(text)), None


def load_curve(run_dir: str | Path) -> pd.DataFrame | None:
    """curve.csv of a run (sorted by step), or its TensorBoard `curve/*` scalars when only those exist or the
    csv is broken (read_numeric_csv: a truncated curve is never drawn)."""
    run_dir = Path(run_dir)
    p = run_dir / "curve.csv"
    df = read_numeric_csv(p, CURVE_REQUIRED)[0] if p.is_file() else None
    if df is None:
        df = _read_tb_curve(run_dir)
    if df is None or df.empty or "step" not in df.columns:
        return None
    return df.sort_values("step", kind="mergesort").reset_index(drop=True)


def load_test_curve(run_dir: str | Path) -> pd.DataFrame | None:
    """The run's checkpoint tests (metrics.json `test_curve`, eval.at_checkpoints: step, test_success_rate,
    ...; the final test is its last row), or None when it has none."""
    m, err = read_json_object(Path(run_dir) / "metrics.json")
    rows = (m or {}).get("test_curve") if not err else None
    if not rows:
        return None
    df = pd.DataFrame(rows)
    return df if {"step", "test_success_rate"} <= set(df.columns) else None


def load_trace(run_dir: str | Path) -> pd.DataFrame | None:
    """episode_trace.csv (step, fingertip_dist_pregrasp, obj_height) of a run, if written and whole."""
    p = Path(run_dir) / "episode_trace.csv"
    df = read_numeric_csv(p, TRACE_COLUMNS)[0] if p.is_file() else None
    if df is None or df.empty:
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
