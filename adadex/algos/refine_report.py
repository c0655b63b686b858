"""The refine search reports (results/refine/<task>.json): their markdown table and whether one is a shipped grasp's."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np


def report_table(report_dir: Path) -> str:
    """Markdown table of the per-task search reports in `report_dir` (<task>.json)."""
    lines = ["| task | shipped | success | contact-gate steps | perturbed-pose replays lifted | edit (approach, lateral, height m; squeeze rad; extra lift m) "
             "| population x generations run | simulated steps | search commit |", "|---|---|---|---|---|---|---|---|---|"]
    for f in sorted(Path(report_dir).glob("*.json")):
        d = json.loads(f.read_text())
        r = d["refined"]
        e, st = r["edit"], r["settings"]
        robust = f"{r['robust_wins']} of {st['robust_episodes']}" if r["success"] and r.get("robust_wins") is not None else "-"
        if robust != "-":
            how = [f"sigma {st.get('robust_sigma', 0.2):g}"] + (["moved with the object"] if st.get("robust_move") else [])
            if any(st.get("robust_estimate_noise") or ()):
                how.append("to an estimate {:g} mm / {:g} deg off".format(*st["robust_estimate_noise"]))
            if st.get("robust_hold_s") is not None:
                how.append(f"held {st['robust_hold_s']:g} s after the horizon")
            if st.get("robust_fresh"):
                how.append("new poses each generation")
            robust += f" ({', '.join(how)})"
            if r.get("validation_wins") is not None:
                robust += f"; {r['validation_wins']} of {st['validate_episodes']} validation poses (best of {st['validate_top']})"
        yaw = f"; grasp yaw {np.degrees(e['grasp_yaw']):.0f} deg" if "grasp_yaw" in e else ""
        lines.append(f"| {d['task']} | {'yes' if r.get('shipped') else 'no: ' + d['reason']} | {r['success']} | "
                     f"{r['contact_gate_steps']} | {robust} | {e['approach']:.3f}, {e['lateral']:.3f}, {e['height']:.3f}; "
                     f"{e['squeeze']:.2f}; {e['extra_lift']:.3f}{yaw} | {r['settings']['population']} x {len(r['curve'])} | "
                     f"{r['simulated_steps']:,} | {str(r['search_git_commit'])[:7]} |")
    return "\n".join(lines)


def reports_a_shipped_grasp(report: Path) -> bool:
    """Whether `report` is the report of a grasp that shipped (a search that ships nothing must not replace it)."""
    try:
        return bool(json.loads(report.read_text())["refined"].get("shipped"))
    except (OSError, ValueError, KeyError, TypeError):
        return False
