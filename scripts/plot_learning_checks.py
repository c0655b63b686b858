"""Episode return and demo progress against steps for the training-speed learning checks (issue 8).

The checks run 64k steps, where no run contacts or lifts yet, so success curves are flat zeros. This
figure shows what does move: the trajectory-following signal. One line per run, one colour per setting.
    python scripts/plot_learning_checks.py [--out docs/figures/learning_checks_mustard_pose1.png]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import pandas as pd  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
SETTINGS = {  # label -> run folders (results/<sweep>/<exp>/<env>)
    "sync, 8 epochs x 8 minibatches (default)": ["async_check/ours_fixed_sync", "update_check/ours_fixed_e8mb8"],
    "async collector, 8 x 8": ["async_check/ours_fixed_async"],
    "sync, 4 epochs x 4 minibatches": ["update_check/ours_fixed_e4mb4"],
}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--env", default="mustard_pose1")
    ap.add_argument("--results", type=Path, default=ROOT / "results")
    ap.add_argument("--smooth", type=int, default=8, help="rolling mean over this many logged batches")
    ap.add_argument("--out", type=Path, default=ROOT / "docs" / "figures" / "learning_checks_mustard_pose1.png")
    args = ap.parse_args()
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.6))
    found = 0
    for (label, folders), colour in zip(SETTINGS.items(), ("tab:blue", "tab:orange", "tab:green")):
        first = True
        for folder in folders:
            for curve in sorted((args.results / folder / args.env).glob("seed_*/curve.csv")):
                c = pd.read_csv(curve)
                for ax, col in zip(axes, ("episode_return", "demo_progress")):
                    y = c[col].rolling(args.smooth, min_periods=1).mean()
                    ax.plot(c["step"] / 1e3, y, color=colour, lw=1.2, label=label if first and ax is axes[0] else None)
                first = False
                found += 1
    if not found:
        raise SystemExit(f"no curve.csv under {args.results} for the learning-check runs of {args.env}")
    for ax, title in zip(axes, ("episode return", "demo progress (max per episode)")):
        ax.set_xlabel("environment steps (thousands)")
        ax.set_title(title)
        ax.grid(alpha=0.3)
    fig.suptitle(f"Learning checks, ours at a fixed pose, {args.env}, budget=cpu, 64k steps (one line per seed, "
                 f"rolling mean of {args.smooth} batches)", fontsize=9)
    fig.legend(loc="lower center", ncol=3, fontsize=8, frameon=False)
    fig.tight_layout(rect=(0, 0.08, 1, 0.95))
    args.out.parent.mkdir(parents=True, exist_ok=True)
    tmp = args.out.with_suffix(".tmp.png")
    fig.savefig(tmp, dpi=110)
    tmp.replace(args.out)  # atomic: no half-written figure
    print(f"wrote {args.out} ({found} runs)")


if __name__ == "__main__":
    main()
