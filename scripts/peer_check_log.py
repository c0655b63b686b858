"""The peer check's other side (issue 29 item 6): ManiSkill's own `examples/baselines/ppo/ppo_cpu.py` prints
its deterministic evaluations to stdout; this turns that log into JSON lines, one per evaluation, so the
peer's steps-to-success can stand beside this project's curve.csv.

    python scripts/peer_check_log.py <ppo_cpu stdout log> --out results/diagnosis/peer_check/<name>.jsonl \
        [--meta key=value ...]

Each row: step (global_step of the iteration that evaluated), eval_<metric> for every `eval_<metric>_mean=`
line of that evaluation (success_once, success_at_end, return, episode_len, reward), and the --meta pairs.
"""

from __future__ import annotations

import argparse
import re
import sys
from pathlib import Path

from adadex.io import write_jsonl_atomic

EPOCH = re.compile(r"^Epoch: (\d+), global_step=(\d+)$")
METRIC = re.compile(r"^eval_(\w+)_mean=([-+0-9.eE]+|nan)$")


def parse(text: str) -> list[dict]:
    """One row per evaluation block (the `eval_*_mean=` lines after an `Evaluating` line)."""
    rows: list[dict] = []
    step, row = None, None
    for line in text.splitlines():
        line = line.strip()
        if m := EPOCH.match(line):
            step, row = int(m[2]), None
        elif line == "Evaluating":
            row = {"step": step}
            rows.append(row)
        elif (m := METRIC.match(line)) and row is not None:
            row[f"eval_{m[1]}"] = float(m[2])
    return [r for r in rows if len(r) > 1]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("log", type=Path)
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--meta", nargs="*", default=[], help="key=value pairs added to every row")
    args = ap.parse_args(argv)
    try:
        text = args.log.read_text()
    except OSError as e:
        print(f"error: cannot read {args.log}: {e.strerror}", file=sys.stderr)
        return 2
    meta = dict(kv.split("=", 1) for kv in args.meta if "=" in kv)
    rows = [{**r, **meta} for r in parse(text)]
    if not rows:
        print(f"error: {args.log} holds no evaluation (no 'eval_*_mean=' lines after 'Evaluating')", file=sys.stderr)
        return 2
    write_jsonl_atomic(args.out, rows)
    print(f"wrote {len(rows)} evaluations to {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
