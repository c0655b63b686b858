"""Results contract (DESIGN.md section 7): results_dir/<sweep>/<exp>/<env>/seed_<k>/{metrics.json, curve.csv}.

A multirun that also sweeps other keys (`budget.total_steps=0,192`, `curriculum.zeta=0.5,0.9`) puts each
job one folder deeper, `seed_<k>/<key>=<value>[,...]/`, so two configs never share (and overwrite) one
result; metrics.json names that folder in `variant`.

Both files are written atomically, and the resolved config of the run goes beside them (config.yaml).
Keys / columns are a contract: extend, never rename.

Provenance (DESIGN.md section 7): `git_commit` is the full sha, with `-dirty` when tracked files differ from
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
import platform
import subprocess
from pathlib import Path
from typing import Any

from adadex.io import write_json_atomic, write_text_atomic

CURVE_COLUMNS = ("step", "success_rate", "sigma", "demo_progress", "contact_rate", "episode_return",
                 "episodes", "frames_per_s", "wall_clock_s")
METRICS_REQUIRED = ("exp", "env", "seed", "budget", "total_steps", "test_success_rate", "test_episodes",
                    "wall_clock_s", "git_commit", "machine", "versions", "config_hash", "reference_hash")
CONFIG_NAME = "config.yaml"  # the resolved config, beside metrics.json
REPO_ROOT = Path(__file__).resolve().parents[2]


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


# Tracked output folders: their uncommitted changes (results being written, re-tested or annotated,
# regenerated tables) do not change the code that makes a result, so they do not make a tree dirty.
OUTPUT_DIRS = ("results", "paper_tables/generated")


def git_commit() -> str:
    """Full sha of HEAD, plus `-dirty` when tracked files outside OUTPUT_DIRS differ from it (untracked
    files do not count)."""
    root = REPO_ROOT
    try:
        sha = subprocess.run(["git", "rev-parse", "HEAD"], cwd=root, capture_output=True, text=True, timeout=10).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no", "--", ".",
                                *(f":(exclude){d}" for d in OUTPUT_DIRS)], cwd=root,
                               capture_output=True, text=True, timeout=10).stdout.strip()
        return (sha + ("-dirty" if dirty else "")) if sha else "unknown"
    except Exception:  # noqa: BLE001
        return "unknown"


def repo_relative(path: str | Path) -> str:
    """`path` relative to the repository root when it lies inside it (so metrics name files portably)."""
    try:
        return Path(path).resolve().relative_to(REPO_ROOT.resolve()).as_posix()
    except ValueError:
        return str(path)


def is_dirty(commit: str | None) -> bool:
    return str(commit or "").endswith("-dirty")


def _inside_repo_and_tracked_place(path: Path) -> bool:
    """True when `path` lies inside this repository and git does not ignore it (a result there could be committed)."""
    try:
        rel = Path(path).resolve().relative_to(REPO_ROOT.resolve())
    except ValueError:
        return False
    if not (REPO_ROOT / ".git").exists():
        return False
    try:
        r = subprocess.run(["git", "check-ignore", "-q", "--no-index", str(rel / "metrics.json")], cwd=REPO_ROOT,
                           capture_output=True, text=True, timeout=10)
    except Exception:  # noqa: BLE001 - no git: nothing can be committed from here
        return False
    return r.returncode != 0  # 0 = ignored


def dirty_tree_refusal(results_dir: str | Path, allow_dirty: bool, commit: str | None = None) -> str | None:
    """The one-line refusal of a results-producing run on a tree with uncommitted changes, or None.

    Refused: the tree is dirty, results_dir could be committed (inside the repository, not git-ignored)
    and allow_dirty is false. Runs into ignored folders (outputs/, runs/) or outside the repository (tests'
    temp dirs) are never refused; their metrics carry the -dirty commit like any other."""
    commit = git_commit() if commit is None else commit
    if allow_dirty or not is_dirty(commit):
        return None
    if not _inside_repo_and_tracked_place(Path(results_dir)):
        return None
    return (f"the working tree has uncommitted changes (commit {commit}) and results_dir {results_dir} can be "
            "committed: commit first (or run from a clean `git worktree`), or pass allow_dirty=true to record "
            "a result labelled dirty")


def machine() -> dict[str, Any]:
    import os

    import torch

    info: dict[str, Any] = {"host": platform.node(), "platform": platform.platform(), "cpu": platform.processor() or platform.machine(),
                            "cpu_count": os.cpu_count()}
    # The CPU model and its vector extensions: PhysX's CPU results can differ in the last bits between them,
    # and a contact-rich rollout can turn that into a different outcome (docs/retargeting.md, version 3).
    try:
        text = Path("/proc/cpuinfo").read_text()
        model = next((ln.split(":", 1)[1].strip() for ln in text.splitlines() if ln.startswith("model name")), None)
        flags = next((ln.split(":", 1)[1].split() for ln in text.splitlines() if ln.startswith("flags")), [])
        if model:
            info["cpu_model"] = model
        info["cpu_simd"] = sorted(f for f in set(flags) if f in ("sse4_2", "avx", "avx2", "fma", "avx512f"))
    except OSError:  # not Linux
        pass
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
