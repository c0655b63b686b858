"""Run the benchmark scripts (benchmarks/bench_<name>.py); each prints JSON lines with a "bench" key.

    python benchmarks/run_all.py            # every CPU benchmark
    python benchmarks/run_all.py env_step   # one of them
    python benchmarks/run_all.py --gpu      # the GPU benchmark (bench_gpu.py)
"""

from __future__ import annotations

import argparse
import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
GPU_BENCHES = {"gpu"}


def available() -> list[str]:
    return sorted(p.stem.removeprefix("bench_") for p in HERE.glob("bench_*.py"))


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("name", nargs="?", default="", help="one benchmark name (default: all CPU ones)")
    parser.add_argument("--gpu", action="store_true", help="run the GPU benchmark")
    args = parser.parse_args()
    names = available()
    if args.gpu:
        selected = ["gpu"]
    elif args.name:
        selected = [args.name]
    else:
        selected = [n for n in names if n not in GPU_BENCHES]
    unknown = [n for n in selected if n not in names]
    if unknown:
        print(f"unknown benchmark {unknown[0]!r}; available: {', '.join(names)}", file=sys.stderr)
        return 2
    rc = 0
    for name in selected:
        proc = subprocess.run([sys.executable, str(HERE / f"bench_{name}.py")], cwd=HERE.parent)
        if proc.returncode != 0:
            print(f"benchmark {name!r} failed with exit code {proc.returncode}", file=sys.stderr)
            rc = 1
    return rc


if __name__ == "__main__":
    sys.exit(main())
