"""`python -m adadex.demos generate|show|plot`: build, inspect and draw the shipped demonstrations."""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
from pathlib import Path

import numpy as np

from adadex.demos import DATA_DIR, DEMO_NAMES, DemoError, HumanDemo, load_demo


def _generate(out: Path, names) -> list[Path]:
    from tqdm import tqdm

    from adadex.demos.synthetic import generate_demo

    paths = []
    for name in tqdm(names, desc="synthetic demos", unit="demo"):
        path = out / f"{name}.npz"
        generate_demo(name).save(path)
        os.chmod(path, 0o644)  # atomic writes come from mkstemp (0600); shipped data should be readable
        paths.append(path)
    return paths


def _foreign(out: Path, names) -> list[str]:
    """The files `generate` would overwrite that it did not write: a demo whose provenance is not
    synthetic (e.g. a converted DexYCB recording), or a file that is no readable demo at all."""
    found = []
    for name in names:
        path = out / f"{name}.npz"
        if not path.exists():
            continue
        try:
            source = HumanDemo.load(path).provenance.get("source")
        except Exception:  # noqa: BLE001 - unreadable: certainly not a file this command wrote
            source = "unreadable"
        if source != "synthetic":
            found.append(f"{path} ({source})")
    return found


def _check(names) -> int:
    bad = 0
    with tempfile.TemporaryDirectory() as tmp:
        for path in _generate(Path(tmp), names):
            shipped = DATA_DIR / path.name
            if not shipped.exists():
                print(f"MISSING {shipped}")
                bad += 1
            elif shipped.read_bytes() != path.read_bytes():
                a, b = HumanDemo.load(shipped), HumanDemo.load(path)
                diff = max(float(np.max(np.abs(getattr(a, k) - getattr(b, k))))
                           for k in ("keypoints", "wrist_quat", "object_pose"))
                print(f"DIFFERS {shipped} (max |diff| = {diff:.3g})")
                bad += 1
    print(f"{len(names) - bad}/{len(names)} shipped demos match the generator")
    return 1 if bad else 0


def _load(name: str) -> HumanDemo:
    """load_demo, with any unreadable content (e.g. provenance that is not JSON) as one DemoError line."""
    try:
        return load_demo(name)
    except DemoError:
        raise
    except json.JSONDecodeError as e:
        raise DemoError(f"demo {name}: provenance is not valid JSON ({e.msg} at char {e.pos})") from None
    except (ValueError, TypeError, AttributeError, KeyError) as e:
        first = str(e).strip().splitlines()[0] if str(e).strip() else ""
        raise DemoError(f"demo {name}: cannot read it: {type(e).__name__}: {first}") from None


def summary(demo: HumanDemo) -> str:
    p = demo.provenance
    lift = demo.object_pose[-1, 2] - demo.object_pose[0, 2]
    return (f"{demo.name}: {p.get('source')} {demo.object_id}, {demo.num_frames} frames @ {demo.fps:g} fps, "
            f"grasp {p.get('grasp_type', '?')}, pregrasp frame {p.get('pregrasp_frame', '?')}, "
            f"object start ({demo.object_pose[0, 0]:+.3f}, {demo.object_pose[0, 1]:+.3f}, "
            f"{demo.object_pose[0, 2]:.3f}) m, lift {lift:.3f} m")


def plot(demo: HumanDemo, out: Path, frames=None) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from adadex.demos.hand_skeleton import HAND
    from adadex.demos.synthetic import object_corners
    from adadex.geometry import quat_to_matrix_np
    from adadex.objects import OBJECTS

    t_total = demo.num_frames
    pre = int(demo.provenance.get("pregrasp_frame", t_total // 3))
    if frames is None:
        frames = sorted({0, pre // 2, pre, min(pre + 15, t_total - 1), t_total - 1})
    spec = OBJECTS[demo.object_id]
    corners = object_corners(spec)
    edges = [(i, j) for i in range(8) for j in range(i + 1, 8) if bin(i ^ j).count("1") == 1]
    fig = plt.figure(figsize=(8, 7))
    ax = fig.add_subplot(projection="3d")
    cmap = plt.get_cmap("viridis")
    for n, t in enumerate(frames):
        c = cmap(n / max(1, len(frames) - 1))
        kp = demo.keypoints[t]
        for a, b in HAND.bone_pairs():
            ax.plot(*zip(kp[a], kp[b]), color=c, lw=1.5)
        ax.scatter(*kp[[4, 8, 12, 16, 20]].T, color=c, s=10)
        r = quat_to_matrix_np(demo.object_pose[t, 3:])
        w = demo.object_pose[t, :3] + corners @ r.T
        for i, j in edges:
            ax.plot(*zip(w[i], w[j]), color=c, lw=0.8, ls="--")
        ax.text(*kp[0], f"t={t}", color=c, fontsize=8)
    ax.plot(*demo.wrist.T, color="grey", lw=0.8)
    pts = np.concatenate([demo.keypoints.reshape(-1, 3), demo.object_pose[:, :3]])
    lo, hi = pts.min(0), pts.max(0)
    mid, half = (lo + hi) / 2, (hi - lo).max() / 2 + 0.02
    ax.set_xlim(mid[0] - half, mid[0] + half)
    ax.set_ylim(mid[1] - half, mid[1] + half)
    ax.set_zlim(max(0.0, mid[2] - half), max(0.0, mid[2] - half) + 2 * half)
    ax.set_xlabel("x [m] (robot at -x)")
    ax.set_ylabel("y [m]")
    ax.set_zlabel("z [m]")
    ax.view_init(elev=22, azim=-130)
    ax.set_title(f"{demo.name} ({demo.provenance.get('source')}): frames {frames}", fontsize=10)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110, bbox_inches="tight")
    plt.close(fig)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m adadex.demos", description=__doc__)
    sub = ap.add_subparsers(dest="cmd", required=True)
    g = sub.add_parser("generate", help="write the synthetic demos as npz")
    g.add_argument("--out", type=Path, default=DATA_DIR)
    g.add_argument("--check", action="store_true", help="verify the shipped files equal a fresh generation")
    g.add_argument("--force", action="store_true", help="overwrite files that are not synthetic demos")
    g.add_argument("names", nargs="*", default=list(DEMO_NAMES))
    s = sub.add_parser("show", help="one-line summary of a demo (name or npz path)")
    s.add_argument("name")
    p = sub.add_parser("plot", help="draw the skeleton at a few frames with the object box")
    p.add_argument("name")
    p.add_argument("--out", type=Path, required=True)
    p.add_argument("--frames", type=int, nargs="*")
    args = ap.parse_args(argv)
    try:
        if args.cmd == "generate":
            unknown = [n for n in args.names if n not in DEMO_NAMES]
            if unknown:
                raise DemoError(f"unknown demo(s) {unknown}; known: {', '.join(DEMO_NAMES)}")
            if args.check:
                return _check(args.names)
            foreign = [] if args.force else _foreign(args.out, args.names)
            if foreign:
                raise DemoError(f"refusing to overwrite what generate did not write: {', '.join(foreign)}; "
                                "pass --force to replace it")
            paths = _generate(args.out, args.names)
            print(f"wrote {len(paths)} demos to {args.out}")
        elif args.cmd == "show":
            print(summary(_load(args.name)))
        elif args.cmd == "plot":
            plot(_load(args.name), args.out, args.frames)
            print(f"wrote {args.out}")
    except DemoError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
