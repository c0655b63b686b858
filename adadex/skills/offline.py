"""Offline selector: no network, no vision, no model. Feasibility from the scene state, preference from rules.

Rules (docs/skills.md, "offline"):
1. Skills whose preconditions fail for the scene (object category, standing | lying) are excluded,
   whatever the instruction says.
2. The instruction is normalised (case, contractions, hyphens) and cut into clauses (at punctuation and
   at but / while / so / since / because / when / and / or ...). Every place on the bottle it names
   becomes a *mention* with a height along the standing bottle (0 = table, 1 = cap):
   - part words (bottom, base, underside / middle, centre, label / shoulder, neck, top, cap, lid, ...),
     adjective + part ("lower half", "upper middle", "top third"), "high up", "further down", "up top";
   - relative descriptions: superlatives ("highest", "lowest"), fractions ("two thirds of the way up",
     "halfway up", "the lower third"), "above / below / under X" (X's height +- a step, smaller after
     "a little", "just", "slightly"), "near / closest to / touching / resting on the table" (0) and
     "farthest / away from the table" (1), "the end pointing at the ceiling" (1), "where it sits" (0),
     "where it narrows / tapers / the thin part" (the neck and shoulders), "the other / opposite end"
     (the mirror of the place named before), "there" / "that part" (the place named before);
   - who takes it: a place in a clause whose subject is the speaker ("I'll hold the cap", "let me have",
     "for me to", "my hand goes on", "... is mine") is the speaker's, so the robot keeps off it; "you",
     "yours", an imperative or a passive ask for the robot. A speaker clause that opens, unscrews or
     refills the bottle without naming a part keeps the cap free;
   - exclusion: not / never / no / without / avoid / except / other than / rather than / instead of /
     apart from / "anywhere but" / "keep (your hand) off" / "stay away from" / "clear of" / leave
     negate the places after them in the clause (an even count cancels); a place followed by a state it
     must keep or a reason to leave it alone ("stays free", "clear", "accessible", "within reach",
     "untouched", "uncovered", "off limits", "sticky", "loose", "isn't covered", "can be inspected")
     is excluded too. A bare noun phrase after and / or keeps the previous clause's negation and speaker.
3. Decision among the feasible skills: each excluded mention removes the feasible skill whose
   `grasp_height` is nearest to it (while another remains); then the robot's mentions vote for the
   remaining skill nearest to them (the majority; a tie, or "X or Y", reads as no preference).
4. No usable preference -> the feasible skill with the highest recorded success rate, else the first
   feasible skill in manifest order.
The rationale names the words that decided the choice.
Limits: hand-written rules, not language understanding (docs/skills.md lists what they miss); the
image is never read (the orientation comes from the state, an estimated pose or --scene).
"""

from __future__ import annotations

import re
from typing import Any

from adadex.skills.instruction import Mention, Preference, parse_instruction
from adadex.skills.library import Scene, Skill, SkillLibrary, feasible
from adadex.skills.selectors import Selection, SelectorError, check_instruction, skill_list

# ---------------------------------------------------------------- decision


_SOURCE = {"flag": "as given", "state": "from the simulator state", "pose": "from the object pose"}


def _where(h: float) -> str:
    if h < 0.15:
        return "the very bottom"
    if h < 0.35:
        return "a low grasp"
    if h <= 0.6:
        return "the middle"
    if h < 0.9:
        return "a high grasp"
    return "the top"


def _nearest(h: float, cands: list[tuple[int, Skill]]) -> tuple[int, Skill] | None:
    withh = [c for c in cands if c[1].grasp_height is not None]
    return min(withh, key=lambda c: abs(c[1].grasp_height - h)) if withh else None


def _quote(m: Mention) -> str:
    why = f" ({'; '.join(m.why[:2])})" if m.why else ""
    return f"'{m.words}'{why}"


def _quotes(ms: list[Mention], sep: str = " and ", most: int = 4) -> str:
    """The quoted mentions (at most `most`, then how many more), for the rationale."""
    out = sep.join(_quote(m) for m in ms[:most])
    return out + (f" (and {len(ms) - most} more)" if len(ms) > most else "")


# Common words of an English grasp instruction: an instruction with none of them (and no place the parser read) was
# not understood, e.g. one in another language.
ENGLISH_WORDS = frozenset("""grab grasp hold lift move pick please raise take the this up with bottle bleach cleanser
container jug object cap bottom top middle side handle neck low high lower upper""".split())


def understands_any(instruction: str) -> bool:
    """Whether `instruction` holds any word of ENGLISH_WORDS (an empty instruction counts as understood)."""
    words = re.findall(r"[a-z]+", str(instruction).lower())
    return not words or any(w in ENGLISH_WORDS for w in words)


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
        """The skill for `instruction` among those whose preconditions hold in `scene`; the rationale names the
        words that decided it, or says that none were understood and which default was taken."""
        sk = skill_list(skills)
        check_instruction(instruction, allow_empty=True)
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
        choice, why, s2 = self._decide(pref, cands)
        understood = understands_any(instruction) or bool(pref.mentions)
        if not understood:  # say so, rather than read it as "no place named"
            s2 = ("The selector understood none of the instruction's words (it reads English instructions), so "
                  "they cannot decide the choice.")
        if choice is None:
            choice, why = self._default(cands if why is None else why)
            s3 = f"Chose skill {choice[0] + 1} ({choice[1].name}) because {why}."
        else:
            s3 = f"Chose skill {choice[0] + 1} ({choice[1].name}), {why}."
        details = {"scene": sc.orientation, "feasible": [s.name for _, s in cands], "understood": understood,
                   "preference": {"wants": pref.wants, "avoids": pref.avoids, "no_preference": pref.no_preference,
                                  "words": pref.words, "mentions": [m.to_dict() for m in pref.mentions]}}
        return Selection(choice[0], choice[1].name, " ".join([s1, s2, s3]), backend=self.name, details=details)

    def _decide(self, pref: Preference, cands: list[tuple[int, Skill]]) -> tuple[Any, Any, str]:
        """(choice | None, reason | remaining candidates for the default, sentence on the words)."""
        ms = pref.mentions
        if len(cands) == 1:
            said = f" (it read {_quotes(ms, '; ')})" if ms else ""
            return cands[0], "the only feasible skill", f"The instruction's words cannot change that{said}."
        if not any(c[1].grasp_height is not None for c in cands):
            return None, cands, "No feasible skill has a grasp height to compare places with."
        removed: dict[str, list[Mention]] = {}
        remaining = list(cands)
        for m in pref.excluded:
            near = _nearest(m.height, remaining)
            if near is not None and len(remaining) > 1:
                removed.setdefault(near[1].name, []).append(m)
                remaining = [c for c in remaining if c[1].name != near[1].name]
            elif near is not None:
                removed.setdefault(near[1].name, []).append(m)
        parts = []
        if removed:
            parts.append("; ".join(f"{_quotes(ms_)}, which rule{'s' if len(ms_) == 1 else ''} out "
                                   f"{name}" for name, ms_ in removed.items() if name not in {c[1].name for c in remaining}
                                   ) or "the excluded places leave no other feasible skill")
        wanted = pref.wanted
        if wanted and not pref.alternatives:
            votes: dict[str, list[Mention]] = {}
            for m in wanted:
                near = _nearest(m.height, remaining)
                if near is not None:
                    votes.setdefault(near[1].name, []).append(m)
            if votes:
                ranked = sorted(votes.items(), key=lambda kv: -sum(m.weight for m in kv[1]))
                if len(ranked) == 1 or sum(m.weight for m in ranked[0][1]) > sum(m.weight for m in ranked[1][1]):
                    name, ms_ = ranked[0]
                    choice = next(c for c in remaining if c[1].name == name)
                    parts.append(f"{_quotes(ms_)}, which ask{'s' if len(ms_) == 1 else ''} for "
                                 f"{_where(sum(m.height for m in ms_) / len(ms_))}")
                    return choice, f"the feasible grasp nearest the place asked for (it grasps "\
                                   f"{round(100 * choice[1].grasp_height)}% of the way up)", \
                        "Words that decided it: " + "; ".join(parts) + "."
                parts.append(f"{_quotes(wanted)}, which ask for places as near one skill as "
                             "the other, read as no preference")
        elif wanted:
            parts.append(f"{_quotes(wanted, ' or ')}, alternatives, read as no preference")
        if len(remaining) == 1 and removed:
            return remaining[0], "the only one left", "Words that decided it: " + "; ".join(parts) + "."
        if parts:
            return None, remaining, "Words that decided it: " + "; ".join(parts) + "."
        if pref.no_preference:
            return None, remaining, f"The instruction states no preference ('{pref.cue_words[0]}')."
        return None, remaining, "The instruction names no place on the bottle."


def guard_selection(sel: Selection, skills: list[Skill], scene: Any, instruction: str) -> Selection:
    """The preconditions guard for any backend: a choice whose preconditions fail for the scene's known
    orientation / object is replaced by the offline selector's choice among the feasible skills.
    Unknown orientation (no state, no pose, no --scene): nothing to check, the choice stands."""
    sc = Scene.coerce(scene)
    if sc.orientation is None and sc.object is None:
        return sel
    why = dict((s.name, w) for _, s, w in feasible(skills, sc)).get(sel.name)
    if why is None:
        return sel
    if sc.orientation is None:
        raise SelectorError(f"{sel.backend or 'selector'} chose {sel.name}, which {why}")
    alt = OfflineSelector().select(None, instruction, skills, scene=sc)
    rationale = (f"Guard: the {sel.backend or 'selector'} chose skill {sel.index + 1} ({sel.name}), which {why}, "
                 f"so the preconditions guard replaced it. " + alt.rationale)
    details = dict(sel.details)
    details["guard"] = {"overridden": sel.name, "reason": why, "backend_rationale": sel.rationale,
                        "replaced_by": alt.name}
    details["offline"] = alt.details
    return Selection(alt.index, alt.name, rationale, backend=sel.backend, details=details)
