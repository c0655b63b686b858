"""python -m adadex.retarget build-all [--force] | build NAME [--force] | plot NAME --out x.png | plot-all
| export-edit METRICS.json ... (an edit search's edited_reference.npz, rebuilt beside its result)"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from adadex.demos.human_demo import DemoError, HumanDemo
from adadex.retarget.reference import ReferenceError

FIG_DIR = Path(__file__).resolve().parents[2] / "docs" / "figures"


def _row(name: str, ref, cached: bool) -> str:
    return (
        f"{name:22s} {ref.num_frames:6d} {1e3 * ref.fingertip_err.mean():9.2f} {1e3 * ref.fingertip_err.max():9.2f} "
        f"{1e3 * ref.ik_err_pos.max():9.3f} {np.degrees(ref.ik_err_rot.max()):9.3f} {ref.pregrasp_index:5d}"
        f"  {'cached' if cached else 'built'}"
    )


HEADER = f"{'reference':22s} {'frames':>6s} {'tip mean':>9s} {'tip max':>9s} {'IK mm':>9s} {'IK deg':>9s} {'pre':>5s}"


def build(names: list[str], force: bool) -> int:
    from tqdm import tqdm

    from adadex.retarget.build import build_cached, demo_path

    rows, bad = [], []
    for name in tqdm(names, desc="retarget", unit="ref"):
        ref, cached = build_cached(demo_path(name), force=force)
        rows.append(_row(name, ref, cached))
        if ref.ik_err_pos.max() >= 5e-3 or np.degrees(ref.ik_err_rot.max()) >= 2.0:
            bad.append(name)
    print(HEADER + "   (tip: per-frame mean over the 5 fingers, mean/max over frames, mm; IK: max over frames)")
    print("\n".join(rows))
    if bad:
        print(f"IK residual over 5 mm / 2 deg on some frame of: {', '.join(bad)}")
        return 1
    return 0


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m adadex.retarget", description=__doc__)
    sub = p.add_subparsers(dest="cmd", required=True)
    b = sub.add_parser("build-all", help="build (or reuse cached) references of all shipped demos")
    b.add_argument("--force", action="store_true")
    b1 = sub.add_parser("build", help="build one reference")
    b1.add_argument("name")
    b1.add_argument("--force", action="store_true")
    pl = sub.add_parser("plot", help="human vs robot fingertips and errors")
    pl.add_argument("name")
    pl.add_argument("--out", required=True)
    sub.add_parser("plot-all", help="docs/figures/retarget_<name>.png for every shipped reference")
    ex = sub.add_parser("export-edit", help="rebuild an edit search's edited_reference.npz beside its metrics.json "
                                            "(for searches run before they wrote one)")
    ex.add_argument("metrics", nargs="+", type=Path)
    a = p.parse_args(argv)
    try:
        from adadex.retarget.build import demo_names, demo_path, load_reference
        from adadex.retarget.plots import plot_reference

        if a.cmd == "build-all":
            names = demo_names()
            if not names:
                print("no shipped demos found (adadex/data/demos/*.npz); run `make demos` first", file=sys.stderr)
                return 1
            return build(names, a.force)
        if a.cmd == "build":
            return build([a.name], a.force)
        if a.cmd == "plot":
            out = plot_reference(load_reference(a.name), HumanDemo.load(demo_path(a.name)), a.out)
            print(out)
            return 0
        if a.cmd == "export-edit":
            from adadex.retarget.edit import export_edited_reference

            for m in a.metrics:
                try:
                    ref, where = export_edited_reference(m)
                except (OSError, ValueError) as e:
                    print(f"export-edit: {e}", file=sys.stderr)
                    return 2
                print(f"{where}: {ref.content_hash()} (edited from {ref.provenance['edit_search']['base_reference_hash']})")
            return 0
        if a.cmd == "plot-all":
            for name in demo_names():
                print(plot_reference(load_reference(name), HumanDemo.load(demo_path(name)), FIG_DIR / f"retarget_{name}.png"))
            return 0
    except (DemoError, ReferenceError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    return 1


if __name__ == "__main__":
    sys.exit(main())
