"""PPO's update under two regimes, from their curves: what each update does to the policy and what it learns.

Panels: approximate KL of each update, the fraction of samples outside the clip range, the critic's explained
variance, and the training episodes' demo progress, against env steps. One line per curve.csv given as
LABEL=PATH (a run's results folder or a checkpoint curve from scripts/checkpoint_curve.py).
    python scripts/plot_update_regime.py "2048 x 4 x 4=results/diagnosis/learning_check_v4/ours/mustard_pose1/seed_0" \\
        "256 x 8 x 8=results/diagnosis/learning_check_v4_small/mustard_pose1_seed_0" --out docs/figures/x.png
"""

from __future__ import annotations

import argparse
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import pandas as pd  # noqa: E402

PANELS = (("kl_approx", "approximate KL per update"), ("clip_fraction", "fraction clipped per update"),
          ("explained_variance", "critic explained variance"), ("demo_progress", "training demo progress"))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("curves", nargs="+", help="LABEL=FOLDER holding curve.csv")
    ap.add_argument("--title", default="PPO update regimes, ours from scratch at the fixed pose")
    ap.add_argument("--smooth", type=int, default=5, help="rolling mean over this many curve rows")
    ap.add_argument("--out", type=Path, required=True)
    a = ap.parse_args()
    fig, axes = plt.subplots(1, len(PANELS), figsize=(4.2 * len(PANELS), 3.6))
    max_step = 0
    for i, item in enumerate(a.curves):
        label, _, folder = item.partition("=")
        path = Path(folder) / "curve.csv"
        if not path.is_file():
            raise SystemExit(f"error: no curve.csv in {folder}")
        c = pd.read_csv(path)
        max_step = max(max_step, int(c["step"].max()))
        for ax, (key, _) in zip(axes, PANELS):
            if key in c.columns:
                y = pd.to_numeric(c[key], errors="coerce").rolling(a.smooth, min_periods=1).mean()
                ax.plot(c["step"] / 1e3, y, color=f"C{i}", lw=1.2, label=label)
    for ax, (_, name) in zip(axes, PANELS):
        ax.set_title(name, fontsize=10)
        ax.set_xlabel("env steps (k)")
        ax.ticklabel_format(axis="y", useOffset=False, style="plain")
        ax.grid(alpha=0.3)
    fig.suptitle(f"{a.title} (up to {max_step / 1e3:.0f}k steps)", fontsize=11)
    handles, labels = axes[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=len(labels), fontsize=9, frameon=False)
    fig.tight_layout(rect=(0, 0.08, 1, 0.95))
    a.out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(a.out, dpi=110)
    print(f"wrote {a.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
