"""Offline selector: no network, no vision. Feasibility from the scene state, preference from a small parser.

Rules (docs/skills.md):
1. Skills whose preconditions fail for the scene (object category, standing | lying) are excluded,
   whatever the instruction says.
2. The instruction is parsed for grasp-location words (bottom / top / middle families), negations
   ("not the top", "avoid the cap", "rather than the base") and explicit no-preference phrases.
3. Among feasible skills: "bottom" -> the lowest grasp (grasp_height), "top" -> the highest,
   "middle" -> the one nearest half height; negated locations remove that skill when others remain.
4. No usable preference -> the feasible skill with the highest recorded success rate, else the first
   feasible skill in manifest order.
Limits: a word list, not language understanding; it ignores the image (needs the orientation from
the state, an estimated pose or --scene) and knows nothing of locations outside its lexicon.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from typing import Any

from adadex.skills.library import Scene, Skill, SkillLibrary, feasible
from adadex.skills.selectors import Selection, SelectorError, skill_list

LOCATION_WORDS: dict[str, str] = {
    # bottom family
    "bottom": "bottom", "base": "bottom", "lower": "bottom", "low": "bottom", "lowest": "bottom",
    "underside": "bottom", "foot": "bottom", "bottommost": "bottom", "beneath": "bottom",
    # top family
    "top": "top", "upper": "top", "uppermost": "top", "cap": "top", "lid": "top", "neck": "top",
    "high": "top", "higher": "top", "highest": "top", "head": "top", "spout": "top", "nozzle": "top",
    "handle": "top", "shoulder": "top", "topmost": "top",
    # middle family
    "middle": "middle", "center": "middle", "centre": "middle", "mid": "middle", "midsection": "middle",
    "waist": "middle", "halfway": "middle", "midway": "middle",
}
NEGATORS = {"not", "never", "avoid", "avoiding", "without", "except", "instead", "rather", "away", "no"}
SCOPE_BREAKS = {"but", "and", ",", ".", ";", "then", "though", "however"}
NEGATION_WINDOW = 6  # a negator negates a location word at most this many tokens later
NO_PREFERENCE = re.compile(
    r"\b(no (particular |specific |real )?preference|(do not|don't|dont) (really )?(care|mind)|"
    r"(does not|doesn't|doesnt) matter|not (important|fussy)|any ?(way|how|where)|any (grasp|grip|part|side)|"
    r"whatever|whichever|however you|up to you|your (choice|call)|either (way|is fine)|wherever|as you (like|see fit))\b"
)


@dataclass
class Preference:
    wants: list[str] = field(default_factory=list)  # location families asked for, in order
    avoids: list[str] = field(default_factory=list)  # negated location families
    no_preference: bool = False  # an explicit "I don't care" phrase
    words: list[str] = field(default_factory=list)  # the words that decided it

    @property
    def target(self) -> str | None:
        """The single location asked for, or None (none / conflicting)."""
        fams = set(self.wants) - set(self.avoids)
        if {"top", "middle"} <= fams and "bottom" not in fams:
            return "top"  # "upper middle"
        return fams.pop() if len(fams) == 1 else None

    @property
    def conflicting(self) -> bool:
        return len(set(self.wants) - set(self.avoids) - {"middle"}) > 1


def _tokens(text: str) -> list[str]:
    t = text.lower().replace("\u2019", "'")
    t = re.sub(r"n't\b", " not", t)
    return re.findall(r"[a-z]+|[,.;]", t)


def parse_instruction(text: str) -> Preference:
    pref = Preference()
    low = (text or "").lower().replace("\u2019", "'")
    if NO_PREFERENCE.search(low):
        pref.no_preference = True
        pref.words.append(NO_PREFERENCE.search(low).group(0))
        low = NO_PREFERENCE.sub(" ", low)
    toks = _tokens(low)
    last_neg = -10**6
    for i, tok in enumerate(toks):
        if tok in SCOPE_BREAKS:
            last_neg = -10**6
            continue
        if tok in NEGATORS:
            last_neg = i
            continue
        fam = LOCATION_WORDS.get(tok)
        if fam is None:
            continue
        if i - last_neg <= NEGATION_WINDOW:
            if fam not in pref.avoids:
                pref.avoids.append(fam)
            pref.words.append(f"not {tok}")
        else:
            if fam not in pref.wants:
                pref.wants.append(fam)
            pref.words.append(tok)
    return pref


def _match(family: str, cands: list[tuple[int, Skill]]) -> tuple[int, Skill] | None:
    withh = [(i, s) for i, s in cands if s.grasp_height is not None]
    if not withh:
        return None
    if family == "bottom":
        return min(withh, key=lambda c: c[1].grasp_height)
    if family == "top":
        return max(withh, key=lambda c: c[1].grasp_height)
    return min(withh, key=lambda c: abs(c[1].grasp_height - 0.5))


_SOURCE = {"flag": "as given", "state": "from the simulator state", "pose": "from the object pose"}
_PHRASE = {"bottom": "the bottom", "top": "the top", "middle": "the middle"}


class OfflineSelector:
    name = "offline"

    def __init__(self, success_root: str | None = None, results_root: str | None = None) -> None:
        self.success_root = success_root  # runs root (as --runs-dir): metrics.json beside the checkpoint
        self.results_root = results_root  # run.py's results_dir (as --results-dir)

    def _default(self, cands: list[tuple[int, Skill]]) -> tuple[tuple[int, Skill], str]:
        rated = [(c, c[1].recorded_success(self.success_root, self.results_root)) for c in cands]
        rated = [(c, r) for c, r in rated if r is not None]
        if rated:
            best = max(rated, key=lambda cr: cr[1])  # max keeps the first on ties (manifest order)
            return best[0], f"it has the highest recorded success rate ({best[1]:.0%})"
        return cands[0], "it is the first feasible skill in the library (no success rates recorded)"

    def select(self, image: Any, instruction: str, skills: list[Skill] | SkillLibrary, scene: Any = None) -> Selection:
        sk = skill_list(skills)
        sc = Scene.coerce(scene)
        if sc.orientation is None:
            raise SelectorError(
                "offline selector needs the object's orientation (--scene standing|lying or an object pose); "
                "it does not read images"
            )
        checks = feasible(sk, sc)
        cands = [(i, s) for i, s, why in checks if why is None]
        excluded = [(s, why) for _, s, why in checks if why is not None]
        obj = sc.object or sk[0].preconditions.object
        if not cands:
            raise SelectorError(f"no skill's preconditions hold for a {sc.orientation} {obj}")
        pref = parse_instruction(instruction)
        s1 = f"The {obj} is {sc.orientation} ({_SOURCE.get(sc.source, sc.source)})"
        if excluded:
            s1 += f", which rules out {', '.join(s.name for s, _ in excluded)}"
        s1 += "."
        choice = None
        target = None if pref.no_preference and not pref.wants else pref.target
        if target is not None:
            choice = _match(target, cands)
            if choice is not None and len(cands) > 1:
                s2 = f"The instruction asks for {_PHRASE[target]}, and {choice[1].name} grasps closest to it."
            elif choice is not None:
                s2 = f"The instruction asks for {_PHRASE[target]}; {choice[1].name} is the only feasible skill."
            else:
                s2 = (f"The instruction asks for {_PHRASE[target]}, which no feasible skill offers for a "
                      f"{sc.orientation} {obj}, so feasibility wins.")
        elif pref.avoids and not pref.wants:
            avoid = {_match(f, cands)[1].name for f in pref.avoids if _match(f, cands) is not None}
            remaining = [c for c in cands if c[1].name not in avoid] or cands
            if len(remaining) < len(cands):
                s2 = f"The instruction rules out {' and '.join(_PHRASE[f] for f in pref.avoids)}, leaving {', '.join(c[1].name for c in remaining)}."
            else:
                s2 = "The instruction's exclusion leaves no other feasible skill."
            cands = remaining
        elif pref.conflicting:
            s2 = "The instruction names conflicting locations, so it is treated as no preference."
        else:
            s2 = "The instruction states no grasp-location preference."
        if choice is None:
            choice, why = self._default(cands)
            s3 = f"Chose skill {choice[0] + 1} ({choice[1].name}) because {why}."
        else:
            s3 = f"Chose skill {choice[0] + 1} ({choice[1].name})."
        details = {"scene": sc.orientation, "feasible": [s.name for _, s in cands] if target is None else
                   [s.name for _, s, w in checks if w is None],
                   "preference": {"wants": pref.wants, "avoids": pref.avoids, "no_preference": pref.no_preference,
                                  "words": pref.words}}
        return Selection(choice[0], choice[1].name, " ".join([s1, s2, s3]), backend=self.name, details=details)
