"""Rewrite the paths a committed result recorded on the machine that made it into portable ones: a `run_dir` or a
`checkpoint` that lies in a runs_dir outside the repository becomes `<runs_dir>/...` (adadex.provenance.portable_path,
what a run records since it exists). Only those two keys of JSON objects (metrics.json, deployment_test.json) change.

    python scripts/portable_paths.py --runs-dir /work/runs [--runs-dir DIR ...] results/diagnosis/learning_check_v6
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from adadex.io import write_json_atomic  # noqa: E402
from adadex.provenance import portable_path  # noqa: E402

KEYS = ("run_dir", "checkpoint")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("paths", nargs="+", type=Path, help="JSON files or folders to search (metrics.json, deployment_test.json)")
    ap.add_argument("--runs-dir", action="append", required=True, help="a runs_dir the recorded paths may lie in")
    a = ap.parse_args()
    missing = [str(p) for p in a.paths if not p.exists()]
    if missing:
        print(f"error: no such file or folder: {', '.join(missing)}", file=sys.stderr)
        return 2
    files = [f for p in a.paths for f in ([p] if p.is_file() else sorted(p.rglob("*.json")))]
    changed = 0
    for f in files:
        try:
            data = json.loads(f.read_text())
        except ValueError:
            continue
        if not isinstance(data, dict):
            continue
        new = dict(data)
        for k in KEYS:
            v = data.get(k)
            if isinstance(v, str) and Path(v).is_absolute():
                for runs in a.runs_dir:
                    p = portable_path(v, runs)
                    if p != v:
                        new[k] = p
                        break
        if new != data:
            write_json_atomic(f, new)
            changed += 1
            print(f"{f}: " + ", ".join(f"{k} -> {new[k]}" for k in KEYS if new.get(k) != data.get(k)))
    print(f"{changed} of {len(files)} files rewritten")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
