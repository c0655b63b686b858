"""The issue-14 learning check: `ours` on the shipped references, demo progress / contact rate / success
against training steps, one panel row per env, beside the zero-action and uniform-random baselines
(evaluated by the same protocol, adadex.rl.baselines) drawn as horizontal lines.

    python scripts/plot_reference_learning_check.py [--results results/diagnosis/learning_check] [--out docs/figures/learning_check_v2.png]
    python scripts/plot_reference_learning_check.py --results results/diagnosis/learning_check_v3 --out docs/figures/learning_check_v3.png --references "the shipped (version-3) references"
    python scripts/plot_reference_learning_check.py --results results/diagnosis/warmstart_anchor --exp ours_warmstart \
        --baselines results/diagnosis/learning_check_v3 --compare results/diagnosis/learning_check_v3:ours --out docs/figures/learning_check_warmstart.png

Training curves are the trainer's logged batch statistics (curve.csv); the baselines are test numbers
(deterministic policy, the run's test sigma), so the lines mark what standing still / flailing earns.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import pandas as pd  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
PANELS = (("demo_progress", "demo progress"), ("contact_rate", "contact rate"), ("success_rate", "success rate"))
BASELINE_KEYS = {"demo_progress": "test_demo_progress", "contact_rate": "test_contact_rate", "success_rate": "test_success_rate"}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--results", type=Path, default=ROOT / "results" / "learning_check")
    ap.add_argument("--exp", default="ours")
    ap.add_argument("--references", default="the version-2 references", help="what the title says the runs used")
    ap.add_argument("--smooth", type=int, default=8, help="rolling mean over this many logged batches")
    ap.add_argument("--out", type=Path, default=ROOT / "docs" / "figures" / "learning_check_v2.png")
    ap.add_argument("--baselines", type=Path, default=None, help="where the baseline_* runs are (default: --results)")
    ap.add_argument("--compare", nargs="*", default=[], metavar="DIR:EXP",
                    help="also draw these runs (e.g. results/diagnosis/learning_check_v3:ours), on the same envs")
    args = ap.parse_args()
    base_dir = args.baselines or args.results
    series = [(args.results, args.exp)] + [(Path(c.rsplit(":", 1)[0]), c.rsplit(":", 1)[1]) for c in args.compare]
    envs = sorted(p.name for p in (args.results / args.exp).glob("*") if p.is_dir())
    if not envs:
        raise SystemExit(f"no runs under {args.results / args.exp}")
    fig, axes = plt.subplots(len(envs), 3, figsize=(12, 2.8 * len(envs)), squeeze=False)
    for r, env in enumerate(envs):
        for results, exp in series:
            for curve in sorted((results / exp / env).glob("seed_*/curve.csv")):
                c = pd.read_csv(curve)
                m = json.loads((curve.parent / "metrics.json").read_text())
                for k, (col, _) in enumerate(PANELS):
                    y = c[col].rolling(args.smooth, min_periods=1).mean()
                    axes[r, k].plot(c["step"], y, lw=1.2,
                                    label=f"{exp} {curve.parent.name} (test {m.get(BASELINE_KEYS[col], float('nan')):.2f})")
        for policy, style in (("zero", "--"), ("random", ":")):
            for mf in sorted((base_dir / f"baseline_{policy}" / env).glob("seed_*/metrics.json")):
                m = json.loads(mf.read_text())
                for k, (col, _) in enumerate(PANELS):
                    axes[r, k].axhline(m[BASELINE_KEYS[col]], color="k", ls=style, lw=1,
                                       label=f"{policy} action (test {m[BASELINE_KEYS[col]]:.2f})")
                break
        for k, (_, title) in enumerate(PANELS):
            ax = axes[r, k]
            ax.set_title(f"{env}: {title}", fontsize=9)
            ax.set_xlabel("env steps")
            ax.grid(alpha=0.3)
            ax.legend(fontsize=6)
    fig.suptitle(f"{args.exp} on {args.references}, budget=cpu (CPU, 2 cores); training-batch curves, "
                 "baselines = test numbers", fontsize=10)
    fig.tight_layout()
    args.out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.out, dpi=110, metadata={"Software": None})
    print(args.out)


if __name__ == "__main__":
    main()
