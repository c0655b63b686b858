"""The version label of a run's robot reference (its content hash -> "v1" .. "v4", docs/retargeting.md): the labels
the tables group runs by, read from the shipped reference files (never rebuilt) and the version-1 hash record."""

from __future__ import annotations

import functools
import json
from pathlib import Path

DATA_DIR = Path(__file__).resolve().parents[1] / "data"


def _v1_hashes() -> dict[str, str]:
    try:
        return dict(json.loads((DATA_DIR / "reference_versions_v1.json").read_text())["references"])
    except (OSError, ValueError, KeyError):
        return {}


@functools.cache
def _replaced_all() -> dict[str, dict[str, str]]:
    try:
        return dict(json.loads((DATA_DIR / "reference_versions_replaced.json").read_text())["references"])
    except (OSError, ValueError, KeyError):
        return {}


def _replaced(task: str | None) -> dict[str, str]:
    """{content hash: label} of `task`'s references shipped once and since replaced (reference_versions_replaced.json,
    read once)."""
    return dict(_replaced_all().get(str(task), {}))


# Docs' names of the shipped reference versions: kinematic references by their retargeting version
# (RETARGET_VERSION 3 = "version 2", docs/retargeting.md), refined ones by adadex.algos.refine's version.
KINEMATIC_LABELS = {3: "v2"}
REFINED_LABELS = {1: "v3"}
PREAPPROACH_LABELS = {1: "v4"}  # the refined reference with adadex.retarget.preapproach's segment in front
_SHIPPED: dict[str, dict[str, str]] = {}


def shipped_labels(task: str) -> dict[str, str]:
    """{content hash: version label} of the shipped reference files of `task`, kinematic
    (adadex/data/references/), refined (adadex/data/references_refined/) and with the pre-approach
    (adadex/data/references_preapproach/); read, never rebuilt."""
    if task not in _SHIPPED:
        from adadex.retarget.reference import RobotReference

        out: dict[str, str] = {}
        for folder in ("references", "references_refined", "references_preapproach"):
            try:
                ref = RobotReference.load(DATA_DIR / folder / f"{task}.npz")
            except Exception:  # noqa: BLE001 - no such task / file: no shipped label
                continue
            if folder == "references":
                v = ref.provenance.get("retarget_version")
                out[ref.content_hash()] = KINEMATIC_LABELS.get(v, f"retarget-v{v}")
            elif folder == "references_preapproach":
                v = ref.provenance.get("preapproach", {}).get("version")
                out[ref.content_hash()] = PREAPPROACH_LABELS.get(v, f"preapproach-v{v}")
            else:
                v = ref.provenance.get("refined", {}).get("version")
                out[ref.content_hash()] = REFINED_LABELS.get(v, f"refined-v{v}")
        _SHIPPED[task] = out
    return _SHIPPED[task]


def effective_reference_hash(h: str | None, task: str | None) -> str | None:
    """A result's reference hash; without one, the version-1 hash of its task (made before References v2)."""
    return h if h else _v1_hashes().get(str(task))


def reference_label(h: str | None, task: str | None = None, version=None) -> str:
    """Version label of a reference hash: "v1" (adadex/data/reference_versions_v1.json; also any result
    without a hash), "v2" / "v3" for the shipped kinematic / refined file (KINEMATIC_LABELS,
    REFINED_LABELS), the label of a replaced one (reference_versions_replaced.json: "v3-first"), else
    "v<k> <hash>" / "<hash>"; "none" for an env without a reference (a built-in
    ManiSkill env)."""
    h = effective_reference_hash(h, task)
    if not h:
        return "none"
    if h in set(_v1_hashes().values()):
        return "v1"
    shipped = shipped_labels(str(task)) if task else {}
    if h in shipped:
        return shipped[h]
    replaced = _replaced(task)
    if h in replaced:
        return replaced[h]
    return f"v{version} {h[:8]}" if version is not None else h[:12]


def current_reference_label(task: str) -> str | None:
    """The version label of the reference a run of `task` uses today (the refined file where one is shipped,
    else the kinematic one: retarget.build.load_reference); None for a task without a shipped reference."""
    labels = set(shipped_labels(str(task)).values())
    refined = [v for v in labels if v in REFINED_LABELS.values() or v.startswith("refined-")]
    return (refined or sorted(labels) or [None])[0]
