"""The training curve a PPO checkpoint holds, written out: for a run still going, or one stopped before its end.

A run writes curve.csv only when it finishes; its checkpoint (every budget.checkpoint_every steps) carries the
curve rows and the checkpoint tests up to then. This writes them, with the run's config, to a folder of their
own (never a results/ run folder: a partial curve is a diagnosis, not a result).
    python scripts/checkpoint_curve.py RUN_DIR OUT_DIR [--commit SHA]
For a finished run, its result folder instead: its curve, config and whole test curve (metrics.json
`test_curve`) beside a source.json that names the result.
    python scripts/checkpoint_curve.py --result RESULT_DIR OUT_DIR [--commit SHA]
"""

from __future__ import annotations

import argparse
import shutil
import sys
from pathlib import Path

import pandas as pd

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from adadex.io import write_json_atomic, write_text_atomic  # noqa: E402
from adadex.rl.checkpoint import CKPT_NAME, load_checkpoint  # noqa: E402


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run_dir", type=Path, help="the run's folder (holding checkpoint.pt and config.yaml), or with "
                    "--result the finished run's result folder (metrics.json, curve.csv, config.yaml)")
    ap.add_argument("out", type=Path, help="folder to write curve.csv, test_curve.csv, config.yaml, checkpoint.json "
                    "(--result: source.json)")
    ap.add_argument("--commit", default=None, help="the commit the run was started from (recorded as given)")
    ap.add_argument("--result", action="store_true", help="run_dir is a finished run's result folder")
    a = ap.parse_args()
    if a.result:
        return finished(a.run_dir, a.out, a.commit)
    ckpt = a.run_dir / CKPT_NAME
    if not ckpt.is_file():
        print(f"error: no {CKPT_NAME} in {a.run_dir}", file=sys.stderr)
        return 2
    st = load_checkpoint(ckpt)
    a.out.mkdir(parents=True, exist_ok=True)
    write_text_atomic(a.out / "curve.csv", pd.DataFrame(st.get("curve") or []).to_csv(index=False))
    write_text_atomic(a.out / "test_curve.csv", pd.DataFrame(st.get("test_curve") or []).to_csv(index=False))
    if (a.run_dir / "config.yaml").is_file():
        shutil.copyfile(a.run_dir / "config.yaml", a.out / "config.yaml")
    info = {"global_step": int(st["global_step"]), "total_steps_planned": int(st["total_steps"]),
            "iterations": int(st["iteration"]), "wall_s": float(st.get("wall_s", 0.0)), "commit": a.commit,
            "note": "a checkpoint's curve: the run was stopped (or is running) before its planned steps"}
    write_json_atomic(a.out / "checkpoint.json", info)
    print(f"{a.out}: {len(st.get('curve') or [])} curve rows to step {info['global_step']} of {info['total_steps_planned']}")
    return 0


def finished(result: Path, out: Path, commit: str | None) -> int:
    """A finished run's curve and whole test curve (every checkpoint test, then the final one), with source.json."""
    import json

    path = result / "metrics.json"
    if not path.is_file():
        print(f"error: no metrics.json in {result}", file=sys.stderr)
        return 2
    m = json.loads(path.read_text())
    rows = m.get("test_curve") or []
    if not rows:
        print(f"error: {path} has no test_curve (run with eval.at_checkpoints=true)", file=sys.stderr)
        return 2
    out.mkdir(parents=True, exist_ok=True)
    cols = ["step"] + sorted({k for r in rows for k in r} - {"step"})
    write_text_atomic(out / "test_curve.csv", pd.DataFrame(rows, columns=cols).to_csv(index=False))
    for name in ("curve.csv", "config.yaml"):
        if (result / name).is_file():
            shutil.copyfile(result / name, out / name)
    try:
        where = result.resolve().relative_to(ROOT).as_posix()
    except ValueError:
        where = str(result)
    write_json_atomic(out / "source.json", {"finished": True, "results": where,
                                            "commit": commit or m.get("git_commit"), "total_steps": int(m["total_steps"])})
    print(f"{out}: {len(rows)} test-curve rows to step {int(m['total_steps'])}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
