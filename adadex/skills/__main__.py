"""CLI: `python -m adadex.skills select|protocol|evalset ...` (docs/skills.md)."""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

from adadex.skills.backends import BACKENDS, make_selector
from adadex.skills.library import SkillError, SkillLibrary
from adadex.skills.selectors import MAX_INSTRUCTION_CHARS, check_instruction

DEFAULT_SET = Path(__file__).with_name("data") / "instructions.jsonl"
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


class _Parser(argparse.ArgumentParser):
    """argparse with a one-line error (no usage block), exit status 2 as before."""

    def error(self, message: str) -> None:  # type: ignore[override]
        self.exit(2, f"error: {message.splitlines()[0] if message else 'bad arguments'} (see {self.prog} --help)\n")


def _vlm_cfg(args: argparse.Namespace) -> dict:
    if args.backend != "vlm":
        return {}
    return {k: v for k, v in {"base_url": args.base_url, "model": args.model, "timeout": args.timeout,
                              "max_retries": args.retries}.items() if v is not None}


def _check_args(args: argparse.Namespace) -> None:
    if args.seed < 0:
        raise SkillError(f"--seed must be >= 0, got {args.seed}")
    if args.retries is not None and args.retries < 0:
        raise SkillError(f"--retries must be >= 0, got {args.retries}")
    if args.timeout is not None and not (args.timeout > 0 and math.isfinite(args.timeout)):
        raise SkillError(f"--timeout must be a number of seconds > 0, got {args.timeout}")
    if getattr(args, "trials", 1) < 1:
        raise SkillError(f"--trials must be >= 1, got {args.trials}")


def check_png(path: str) -> str:
    """The path of a readable PNG file, else a one-line SkillError."""
    p = Path(path)
    if not p.exists():
        raise SkillError(f"--image {path}: no such file")
    if not p.is_file():
        raise SkillError(f"--image {path}: not a file")
    try:
        with p.open("rb") as f:
            head = f.read(len(PNG_MAGIC))
    except OSError as e:
        raise SkillError(f"--image {path}: cannot read it ({e.strerror or type(e).__name__})") from None
    if head != PNG_MAGIC:
        raise SkillError(f"--image {path}: not a PNG file (the camera image must be PNG)")
    try:
        from PIL import Image

        with Image.open(p) as im:
            im.verify()
    except ImportError:  # pragma: no cover - Pillow is a dependency
        pass
    except Exception as e:
        raise SkillError(f"--image {path}: a broken PNG ({type(e).__name__})") from None
    return str(p)


def load_set(path: str | Path | None = None) -> list[dict]:
    p = Path(path) if path else DEFAULT_SET
    try:
        rows = [json.loads(line) for line in p.read_text().splitlines() if line.strip()]
    except OSError as e:
        raise SkillError(f"instruction set {p}: {e.strerror or type(e).__name__}") from None
    except ValueError as e:
        raise SkillError(f"instruction set {p}: not JSON lines ({str(e).splitlines()[0]})") from None
    out = []
    for n, r in enumerate(rows, 1):
        acc = next((r[k] for k in ("accepted", "expected", "skill") if isinstance(r, dict) and k in r), None)
        if not isinstance(r, dict) or "instruction" not in r or "scene" not in r or acc is None:
            raise SkillError(f"instruction set {p}: line {n} needs instruction, scene and accepted (a skill name "
                             "or a list of names)")
        acc = [acc] if isinstance(acc, str) else list(acc)
        out.append({**r, "accepted": acc, "split": str(r.get("split", "all")), "kind": r.get("kind", "?"),
                    "id": r.get("id", f"line-{n}")})
    return out


def evaluate_set(selector, lib: SkillLibrary, rows: list[dict]) -> dict:
    """Accuracy of `selector` on instruction-set rows (overall, per split and per kind) and the misses."""
    out: dict = {"n": 0, "correct": 0, "by_split": {}, "by_kind": {}, "misses": []}
    for r in rows:
        sel = selector.select(None, r["instruction"], lib.skills, scene=r["scene"])
        ok = sel.name in r["accepted"]
        out["n"] += 1
        out["correct"] += ok
        for key, grp in (("by_split", r["split"]), ("by_kind", f"{r['split']}/{r.get('kind', '?')}")):
            g = out[key].setdefault(grp, {"n": 0, "correct": 0})
            g["n"] += 1
            g["correct"] += ok
        if not ok:
            out["misses"].append({"id": r.get("id"), "instruction": r["instruction"], "scene": r["scene"],
                                  "accepted": r["accepted"], "chose": sel.name, "rationale": sel.rationale})
    for g in [out, *out["by_split"].values(), *out["by_kind"].values()]:
        g["accuracy"] = round(g["correct"] / g["n"], 4) if g["n"] else None
    return out


def main(argv: list[str] | None = None) -> int:
    p = _Parser(prog="python -m adadex.skills", description=__doc__)
    sub = p.add_subparsers(dest="cmd", required=True, parser_class=_Parser)
    common = _Parser(add_help=False)
    common.add_argument("--backend", choices=BACKENDS, default="offline")
    common.add_argument("--manifest", default=None, help="skill manifest YAML (default: adadex/skills/skills.yaml)")
    common.add_argument("--seed", type=int, default=0, help="random backend / protocol seed (>= 0)")
    common.add_argument("--base-url", default=None, help="VLM server (else ADADEX_VLM_BASE_URL)")
    common.add_argument("--model", default=None, help="VLM model (else ADADEX_VLM_MODEL)")
    common.add_argument("--timeout", type=float, default=None, help="VLM request timeout (s, > 0)")
    common.add_argument("--retries", type=int, default=None, help="VLM retries after a bad reply (>= 0)")
    common.add_argument("--guard", action="store_true",
                        help="random backend: apply the preconditions guard too (offline and vlm always do)")
    s = sub.add_parser("select", parents=[common], help="select one skill; prints a JSON object")
    s.add_argument("--instruction", required=True, help=f"the request (1..{MAX_INSTRUCTION_CHARS} characters)")
    s.add_argument("--scene", choices=("standing", "lying"), default=None)
    s.add_argument("--image", default=None, help="camera image (PNG)")
    r = sub.add_parser("protocol", parents=[common], help="run the T1..T5 selection protocol")
    r.add_argument("--executor", choices=("policy", "replay", "edit_policy", "none"), default="policy",
                   help="policy: trained checkpoints (adadex.rl.load_policy); replay: reference open loop; "
                        "edit_policy: trained edit rules (edit_rule.npz beside metrics.json under --results-dir); "
                        "none: selection only (success fields null)")
    r.add_argument("--runs-dir", default=None, help="root of the manifest's relative checkpoints (default: its runs_dir)")
    r.add_argument("--results-dir", default=None, help="run.py results_dir for recorded success rates")
    r.add_argument("--device", default="cpu", help="torch device for the policies")
    r.add_argument("--trials", type=int, default=25)
    r.add_argument("--tasks", default=None, help="comma-separated subset, e.g. T1,T4")
    r.add_argument("--out", default="results/selection")
    r.add_argument("--no-images", action="store_true", help="do not render; selectors get the state only")
    e = sub.add_parser("evalset", parents=[common], help="accuracy on the instruction test set (adadex/skills/data)")
    e.add_argument("--set", default=None, help=f"JSON lines file (default: {DEFAULT_SET.name})")
    e.add_argument("--split", default=None, help="dev | heldout | fresh | all, comma-separated for several "
                   "(default: dev for the shipped set, all for --set)")
    e.add_argument("--out", default=None, help="also write the result as JSON here")
    args = p.parse_args(argv)
    try:
        _check_args(args)
        lib = SkillLibrary.load(args.manifest)
        cfg = _vlm_cfg(args)
        if args.backend == "offline" and args.cmd == "protocol":
            cfg = {"success_root": args.runs_dir, "results_root": args.results_dir}
        selector = make_selector(args.backend, seed=args.seed, guard=True if args.guard else None, **cfg)
        if args.cmd == "select":
            instruction = check_instruction(args.instruction)
            image = check_png(args.image) if args.image is not None else None
            if image is None and args.scene is None and args.backend != "random":
                raise SkillError("give --scene standing|lying and/or --image PNG")
            sel = selector.select(image, instruction, lib.skills, scene=args.scene)
            print(json.dumps(sel.to_dict()))
            return 0
        if args.cmd == "evalset":
            rows = load_set(args.set)
            args.split = args.split or ("all" if args.set else "dev")
            splits = {x.strip() for x in args.split.split(",") if x.strip()}
            if "all" not in splits:
                known = {r["split"] for r in rows}
                bad = sorted(splits - known)
                if bad:
                    raise SkillError(f"unknown split {bad[0]!r}; the set has {sorted(known)} (or all)")
                rows = [r for r in rows if r["split"] in splits]
            res = evaluate_set(selector, lib, rows)
            res.update(backend=args.backend, split=args.split, set=str(args.set or DEFAULT_SET.relative_to(
                Path(__file__).resolve().parents[2])))
            if args.out:
                from adadex.io import write_json_atomic
                from adadex.provenance import git_commit, machine
                from adadex.skills.protocol import _skills_modified

                write_json_atomic(Path(args.out), {**res, "git_commit": git_commit(),
                                                   "skills_code_modified": _skills_modified(), "machine": machine(),
                                                   "command": "python -m adadex.skills " + " ".join(
                                                       argv if argv is not None else sys.argv[1:])})
            print(json.dumps({k: res[k] for k in ("backend", "split", "n", "correct", "accuracy", "by_split")}))
            for m in res["misses"]:
                print(f"miss {m['id']}: {m['instruction']!r} ({m['scene']}) -> {m['chose']}, want "
                      f"{'/'.join(m['accepted'])}", file=sys.stderr)
            return 0
        from adadex.skills.protocol import make_executor, run_protocol

        ex_kw = {"device": args.device, "root": args.runs_dir} if args.executor == "policy" else \
            {"results_root": args.results_dir} if args.executor == "edit_policy" else {}
        res = run_protocol(selector, lib, make_executor(args.executor, **ex_kw), trials=args.trials, seed=args.seed,
                           tasks=args.tasks.split(",") if args.tasks else None, out_dir=args.out,
                           backend=args.backend, use_images=not args.no_images,
                           log=lambda m: print(m, file=sys.stderr),
                           command="python -m adadex.skills " + " ".join(argv if argv is not None else sys.argv[1:]))
        summary = {k: {"selected": v["selected"], "success": v["success"], "trials": v["trials"]}
                   for k, v in res["tasks"].items()}
        print(json.dumps({"out": f"{args.out}/{args.backend}/selection.json", "executor": res["executor"],
                          "policies": res["policies"], "tasks": summary}))
        return 0
    except SkillError as e:
        print(f"error: {str(e).splitlines()[0] if str(e) else type(e).__name__}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
