"""CLI: `python -m adadex.skills select ...` and `python -m adadex.skills protocol ...` (docs/skills.md)."""

from __future__ import annotations

import argparse
import json
import sys

from adadex.skills.library import SkillError, SkillLibrary
from adadex.skills.selectors import BACKENDS, make_selector


def _vlm_cfg(args: argparse.Namespace) -> dict:
    if args.backend != "vlm":
        return {}
    return {k: v for k, v in {"base_url": args.base_url, "model": args.model, "timeout": args.timeout,
                              "max_retries": args.retries}.items() if v is not None}


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m adadex.skills", description=__doc__)
    sub = p.add_subparsers(dest="cmd", required=True)
    common = argparse.ArgumentParser(add_help=False)
    common.add_argument("--backend", choices=BACKENDS, default="offline")
    common.add_argument("--manifest", default=None, help="skill manifest YAML (default: adadex/skills/skills.yaml)")
    common.add_argument("--seed", type=int, default=0)
    common.add_argument("--base-url", default=None, help="VLM server (else ADADEX_VLM_BASE_URL)")
    common.add_argument("--model", default=None, help="VLM model (else ADADEX_VLM_MODEL)")
    common.add_argument("--timeout", type=float, default=None, help="VLM request timeout (s)")
    common.add_argument("--retries", type=int, default=None, help="VLM retries after a bad reply")
    s = sub.add_parser("select", parents=[common], help="select one skill; prints a JSON object")
    s.add_argument("--instruction", required=True)
    s.add_argument("--scene", choices=("standing", "lying"), default=None)
    s.add_argument("--image", default=None, help="camera image (PNG)")
    r = sub.add_parser("protocol", parents=[common], help="run the T1..T5 selection protocol")
    r.add_argument("--executor", choices=("policy", "replay", "none"), default="policy",
                   help="policy: trained checkpoints (adadex.rl.load_policy); replay: reference open loop; "
                        "none: selection only (success fields null)")
    r.add_argument("--runs-dir", default=None, help="root of the manifest's relative checkpoints (default: its runs_dir)")
    r.add_argument("--results-dir", default=None, help="run.py results_dir for recorded success rates")
    r.add_argument("--device", default="cpu", help="torch device for the policies")
    r.add_argument("--trials", type=int, default=25)
    r.add_argument("--tasks", default=None, help="comma-separated subset, e.g. T1,T4")
    r.add_argument("--out", default="results/selection")
    r.add_argument("--no-images", action="store_true", help="do not render; selectors get the state only")
    args = p.parse_args(argv)
    try:
        lib = SkillLibrary.load(args.manifest)
        cfg = _vlm_cfg(args)
        if args.backend == "offline" and args.cmd == "protocol":
            cfg = {"success_root": args.runs_dir, "results_root": args.results_dir}
        selector = make_selector(args.backend, seed=args.seed, **cfg)
        if args.cmd == "select":
            if args.image is None and args.scene is None and args.backend != "random":
                raise SkillError("give --scene standing|lying and/or --image PNG")
            sel = selector.select(args.image, args.instruction, lib.skills, scene=args.scene)
            print(json.dumps(sel.to_dict()))
            return 0
        from adadex.skills.protocol import make_executor, run_protocol

        ex_kw = {"device": args.device, "root": args.runs_dir} if args.executor == "policy" else {}
        res = run_protocol(selector, lib, make_executor(args.executor, **ex_kw), trials=args.trials, seed=args.seed,
                           tasks=args.tasks.split(",") if args.tasks else None, out_dir=args.out,
                           backend=args.backend, use_images=not args.no_images,
                           log=lambda m: print(m, file=sys.stderr))
        summary = {k: {"selected": v["selected"], "success": v["success"], "trials": v["trials"]}
                   for k, v in res["tasks"].items()}
        print(json.dumps({"out": f"{args.out}/{args.backend}/selection.json", "executor": res["executor"],
                          "policies": res["policies"], "tasks": summary}))
        return 0
    except SkillError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
