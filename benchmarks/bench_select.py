"""Skill-selection latency on one CPU core (issue 19: the offline default must stay < 0.5 s per instruction).

Prints JSON lines {"bench": "select", "backend": ..., ...}:
- offline: the default selector over every instruction of adadex/skills/data/instructions.jsonl
  (`--repeats` passes): first call (cold: lexicon caches), then mean / p50 / p95 / max per selection;
- guard: the preconditions guard replacing an infeasible choice (what a VLM reply costs on top of the
  server's answer time);
plus the import time of the selector and the machine, commit and command of the run.
The process is pinned to one core (os.sched_setaffinity) and to one thread for the numeric libraries.
"""

import os

for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[_v] = "1"

import argparse  # noqa: E402
import json  # noqa: E402
import platform  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]


def _pin() -> list[int] | None:
    if not hasattr(os, "sched_setaffinity"):
        return None
    cores = sorted(os.sched_getaffinity(0))
    os.sched_setaffinity(0, {cores[0]})
    return sorted(os.sched_getaffinity(0))


def _machine() -> str:
    model = ""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                model = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return f"{platform.machine()} {os.cpu_count()} cores {model}".strip()


def _commit() -> str:
    try:
        c = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, capture_output=True, text=True,
                           timeout=10).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "--", "adadex/skills", "benchmarks/bench_select.py"],
                               cwd=ROOT, capture_output=True, text=True, timeout=10).stdout.strip()
        return c + ("-dirty" if dirty else "") if c else "unknown"
    except (OSError, subprocess.SubprocessError):
        return "unknown"


def _stats(ms: list[float]) -> dict:
    s = sorted(ms)
    return {"n": len(s), "mean_ms": round(sum(s) / len(s), 4), "p50_ms": round(s[len(s) // 2], 4),
            "p95_ms": round(s[min(len(s) - 1, int(0.95 * len(s)))], 4), "max_ms": round(s[-1], 4)}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--repeats", type=int, default=20, help="passes over the instruction set (default 20)")
    args = ap.parse_args()
    if args.repeats < 1:
        print("error: --repeats must be >= 1", file=sys.stderr)
        return 2
    cores = _pin()
    try:
        import torch

        torch.set_num_threads(1)
    except ImportError:
        pass
    t0 = time.perf_counter()
    from adadex.skills import SkillLibrary, make_selector
    from adadex.skills.__main__ import load_set
    from adadex.skills.selectors import Selection, guard_selection

    import_s = time.perf_counter() - t0
    lib = SkillLibrary.load()
    rows = load_set()
    sel = make_selector("offline")
    load = [round(x, 2) for x in os.getloadavg()] if hasattr(os, "getloadavg") else None
    common = {"commit": _commit(), "machine": _machine(), "cpu_affinity": cores, "load_avg_1_5_15": load,
              "command": "python benchmarks/bench_select.py" + (f" --repeats {args.repeats}" if args.repeats != 20
                                                                 else "")}
    t0 = time.perf_counter()
    sel.select(None, rows[0]["instruction"], lib.skills, scene=rows[0]["scene"])
    first_ms = 1e3 * (time.perf_counter() - t0)
    ms = []
    for _ in range(args.repeats):
        for r in rows:
            t0 = time.perf_counter()
            sel.select(None, r["instruction"], lib.skills, scene=r["scene"])
            ms.append(1e3 * (time.perf_counter() - t0))
    out = {"bench": "select", "backend": "offline", "instructions": len(rows), "repeats": args.repeats,
           "import_s": round(import_s, 3), "first_call_ms": round(first_ms, 3), **_stats(ms),
           "under_0_5_s": max(ms) < 500.0, **common}
    print(json.dumps(out))
    bad = Selection(2, "bleach_lying", "VLM said lying.", backend="vlm")
    gm = []
    for _ in range(args.repeats):
        for r in rows:
            if r["scene"] != "standing":
                continue
            t0 = time.perf_counter()
            guard_selection(bad, lib.skills, "standing", r["instruction"])
            gm.append(1e3 * (time.perf_counter() - t0))
    print(json.dumps({"bench": "select", "backend": "guard", "what": "preconditions guard replacing an infeasible "
                      "VLM choice (excludes the server's time)", **_stats(gm), **common}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
