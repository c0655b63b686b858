"""CLI: `python -m adadex.deploy export --skill NAME --object-pose POSE.txt --out DIR` (docs/skills.md)."""

from __future__ import annotations

import argparse
import json
import sys

from adadex.skills.library import SkillError


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m adadex.deploy")
    sub = p.add_subparsers(dest="cmd", required=True)
    e = sub.add_parser("export", help="sim rollout from an object pose -> joint trajectory (CSV + npz [+ mp4])")
    e.add_argument("--skill", required=True, help="skill name from the manifest, e.g. bleach_bottom")
    e.add_argument("--object-pose", required=True, help="4x4 object pose in the table frame (.txt or .npy)")
    e.add_argument("--out", required=True)
    e.add_argument("--executor", choices=("policy", "replay"), default="policy",
                   help="policy: the skill's trained checkpoint (adadex.rl.load_policy); replay: its reference, open loop")
    e.add_argument("--runs-dir", default=None, help="root of the manifest's relative checkpoints (default: its runs_dir)")
    e.add_argument("--device", default="cpu")
    e.add_argument("--manifest", default=None)
    e.add_argument("--no-video", action="store_true")
    e.add_argument("--seed", type=int, default=0)
    args = p.parse_args(argv)
    from pathlib import Path

    if Path(args.out).exists() and not Path(args.out).is_dir():
        print(f"error: --out {args.out} is a file, not a folder (the export writes several files into a folder)",
              file=sys.stderr)
        return 2
    try:
        from adadex.deploy.export import main_export

        info = main_export(args.skill, args.object_pose, args.out, executor=args.executor, manifest=args.manifest,
                           video=not args.no_video, seed=args.seed, runs_dir=args.runs_dir, device=args.device)
    except SkillError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    print(json.dumps({k: info[k] for k in ("skill", "executor", "policies", "steps", "lifted", "lift_m", "max_lift_m", "video")} | {"out": args.out}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
