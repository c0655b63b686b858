"""A learning check's checkpoint tests against env steps: one row per env, panels for the held rate (lifted at the
episode's last step) and demo progress of the deterministic and the sampling policy, and the fraction of training
episodes that lifted / held; the zero-action and uniform-random baselines (same protocol) as horizontal lines, and in
the demo-progress panel the fraction of the env's reference at which it starts to lift its object (the object 1 cm
above its start: a policy that follows its reference less far has not reached the lift).
Reads test_curve.csv + curve.csv of each run folder (a finished run's results folder or a checkpoint export by
scripts/checkpoint_curve.py) and the baselines' metrics.json.

    python scripts/plot_learning_check_tests.py --results results/diagnosis/learning_check_v6_progress \
        --title "..." --out docs/figures/learning_check_v6.png
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import pandas as pd  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]

PANELS = (("held", "test held rate (lifted at the last step)"), ("progress", "test demo progress"),
          ("train", "training episodes: lifted at some step / held"))


def run_reference(config_yaml: Path) -> str | None:
    """The env.reference a run's config names (null: the shipped one)."""
    import yaml

    return (yaml.safe_load(config_yaml.read_text()) or {}).get("env", {}).get("reference")


def lift_onset(task: str, reference: str | None = None) -> float | None:
    """Fraction (0..1) of a run's reference (`reference` as env.reference reads it, adadex.run_config.reference_file)
    at which its object first rises 1 cm above its start (RobotReference.lift_onset_frame); None where the
    reference does not load or never rises."""
    sys.path.insert(0, str(ROOT))
    from adadex.retarget import load_reference
    from adadex.run_config import reference_file

    try:
        path = reference_file(task, reference)
        ref = load_reference(task if path is None else path)
    except Exception:  # noqa: BLE001 - a task without a reference (or a file not on this machine): no line
        return None
    onset = ref.lift_onset_frame()
    return None if onset is None else onset / (ref.num_frames - 1)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--results", type=Path, nargs="+", required=True,
                    help="folder(s) with <exp>/<env>/seed_*/ and baseline_*/ (one row per folder and env)")
    ap.add_argument("--labels", nargs="*", default=None, help="a short name per --results folder for the panel titles "
                    "(default: the folder names)")
    ap.add_argument("--exp", default="ours")
    ap.add_argument("--title", default="learning check")
    ap.add_argument("--smooth", type=int, default=8, help="rolling mean over this many training batches")
    ap.add_argument("--out", type=Path, required=True)
    a = ap.parse_args()
    if a.labels is not None and len(a.labels) != len(a.results):
        raise SystemExit(f"error: --labels needs one name per --results folder ({len(a.results)}), got {len(a.labels)}")
    names = dict(zip(a.results, a.labels or [res.name for res in a.results]))
    rows = [(res, p.name) for res in a.results for p in sorted((res / a.exp).glob("*")) if p.is_dir()]
    if not rows:
        raise SystemExit(f"error: no runs under {', '.join(str(res / a.exp) for res in a.results)}")
    fig, axes = plt.subplots(len(rows), 3, figsize=(14, 2.9 * len(rows)), squeeze=False)
    max_step = 0
    for r, (res, env) in enumerate(rows):
        reference = None
        for s, run in enumerate(sorted((res / a.exp / env).glob("seed_*"))):
            t = pd.read_csv(run / "test_curve.csv")
            c = pd.read_csv(run / "curve.csv")
            reference = run_reference(run / "config.yaml")
            max_step = max(max_step, int(c["step"].max()))
            k = run.name
            axes[r, 0].plot(t["step"] / 1e3, t["test_held_rate"], "o-", color=f"C{s}", ms=3, label=f"{k} deterministic")
            axes[r, 0].plot(t["step"] / 1e3, t["stochastic_test_held_rate"], "x--", color=f"C{s}", ms=3, alpha=0.6,
                            label=f"{k} sampling")
            axes[r, 1].plot(t["step"] / 1e3, t["test_demo_progress"], "o-", color=f"C{s}", ms=3, label=f"{k} deterministic")
            axes[r, 1].plot(t["step"] / 1e3, t["stochastic_test_demo_progress"], "x--", color=f"C{s}", ms=3, alpha=0.6,
                            label=f"{k} sampling")
            for col, style, name in (("success_rate", "-", "lifted"), ("held_rate", ":", "held")):
                y = pd.to_numeric(c[col], errors="coerce").rolling(a.smooth, min_periods=1).mean()
                axes[r, 2].plot(c["step"] / 1e3, y, style, color=f"C{s}", lw=1.2, label=f"{k} {name}")
        for policy, style in (("zero", "--"), ("random", ":")):
            for mf in sorted((res / f"baseline_{policy}" / env).glob("seed_*/metrics.json"))[:1]:
                m = json.loads(mf.read_text())
                for col, key in ((0, "test_held_rate"), (1, "test_demo_progress")):
                    axes[r, col].axhline(m[key], color="k", ls=style, lw=1, label=f"{policy} action ({m[key]:.2f})")
        onset = lift_onset(env, reference)
        if onset is not None:
            axes[r, 1].axhline(onset, color="0.45", ls="-.", lw=1, label=f"reference starts lifting ({onset:.2f})")
        where = f"{names[res]}: {env}" if len(a.results) > 1 else env
        for k, (_, title) in enumerate(PANELS):
            ax = axes[r, k]
            ax.set_title(f"{where}: {title}", fontsize=9)
            ax.set_xlabel("env steps (thousands)")
            ax.set_ylim(-0.03, 1.03)
            ax.ticklabel_format(axis="x", style="plain", useOffset=False)
            ax.grid(alpha=0.3)
            ax.legend(fontsize=6, loc="upper left", bbox_to_anchor=(1.0, 1.0), frameon=False)
    fig.suptitle(f"{a.title} (up to {max_step:,} steps)", fontsize=10)
    fig.tight_layout()
    a.out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(a.out, dpi=110, metadata={"Software": None})
    print(f"wrote {a.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
