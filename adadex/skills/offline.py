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

import difflib
import re
from dataclasses import dataclass, field
from functools import lru_cache
from typing import Any

from adadex.skills.library import Scene, Skill, SkillLibrary, feasible
from adadex.skills.selectors import Selection, SelectorError, check_instruction, skill_list

# ---------------------------------------------------------------- lexicon (heights along a standing bottle)

PART_HEIGHT: dict[str, float] = {
    # bottom
    "bottom": 0.05, "base": 0.05, "foot": 0.05, "underside": 0.0, "bottommost": 0.0, "lowest": 0.0,
    "underneath": 0.0, "lower": 0.25, "low": 0.2,
    # middle
    "middle": 0.5, "center": 0.5, "mid": 0.5, "midpoint": 0.5, "midsection": 0.5, "midway": 0.5,
    "halfway": 0.5, "waist": 0.5, "belly": 0.5, "label": 0.5,
    # top
    "upper": 0.75, "high": 0.8, "higher": 0.8, "shoulder": 0.8, "shoulders": 0.8, "handle": 0.85,
    "neck": 0.9, "top": 0.95, "topmost": 1.0, "uppermost": 1.0, "highest": 1.0, "cap": 1.0, "lid": 1.0,
    "spout": 1.0, "nozzle": 1.0, "tip": 1.0, "mouth": 1.0, "opening": 1.0, "head": 1.0,
}
NARROW_WORDS = {"narrow", "narrows", "narrower", "narrowing", "taper", "tapers", "tapering", "tapered", "thin",
                "thinner", "thins", "slim", "slimmer", "skinny", "necks", "narrowest", "thinnest", "slimmest",
                "skinniest", "slender", "slenderest"}
NARROW_HEIGHT = 0.85  # where a bottle narrows: its shoulders and neck
# parts only after the / its / by ... ("before opening it", "you handle the base", "head for the cap": verbs)
DET_ONLY = {"opening", "head", "tip", "mouth", "handle"}
OBJECT_NOUNS = {"bottle", "bleach", "cleanser", "object", "container", "jug", "one", "thing"}
POINT_UP = {"up", "upward", "upwards", "skyward", "skywards"}
POINT_DOWN = {"down", "downward", "downwards"}
DISTANCE_UNITS = {"cm", "centimeters", "centimeter", "mm", "inch", "inches", "millimeters", "fingers", "finger"}
SECONDARY = {"too", "also", "fine", "okay", "ok", "acceptable", "alternatively", "necessary", "must", "push"}
PRIMARY = {"ideally", "preferably", "prefer", "preferred", "best", "especially", "definitely", "mainly", "mostly"}
FALLBACK_START = {("otherwise",), ("or", "else"), ("if", "not"), ("failing", "that"), ("if", "that", "fails"),
                  ("else",)}
PART_NOUNS = {"part", "half", "end", "section", "portion", "area", "region", "side", "third", "quarter", "bit",
              "piece", "body", "edge", "zone", "segment", "point", "spot", "bits", "parts", "sections"}
ADJ_HEIGHT = {"upper": 0.75, "lower": 0.25, "top": 0.95, "bottom": 0.05, "middle": 0.5, "mid": 0.5,
              "center": 0.5, "high": 0.8, "low": 0.2, "topmost": 1.0, "lowest": 0.0, "highest": 1.0,
              "uppermost": 1.0, "bottommost": 0.0}
SPLIT_HEIGHT = {("upper", "half"): 0.75, ("top", "half"): 0.75, ("lower", "half"): 0.25, ("bottom", "half"): 0.25,
                ("upper", "third"): 0.83, ("top", "third"): 0.83, ("lower", "third"): 0.17,
                ("bottom", "third"): 0.17, ("middle", "third"): 0.5, ("upper", "quarter"): 0.88,
                ("top", "quarter"): 0.88, ("lower", "quarter"): 0.12, ("bottom", "quarter"): 0.12,
                ("upper", "middle"): 0.65, ("lower", "middle"): 0.35, ("upper", "body"): 0.7,
                ("lower", "body"): 0.3}
COMPOUNDS = {("up", "top"): 0.9, ("high", "up"): 0.85, ("up", "high"): 0.85, ("higher", "up"): 0.85,
             ("further", "up"): 0.85, ("farther", "up"): 0.85, ("way", "up"): 0.85, ("low", "down"): 0.15,
             ("down", "low"): 0.15, ("lower", "down"): 0.15, ("further", "down"): 0.15,
             ("farther", "down"): 0.15, ("way", "down"): 0.15, ("farthest", "up"): 0.95, ("farthest", "down"): 0.05,
             ("highest", "up"): 1.0, ("lowest", "down"): 0.0}
ANCHOR_HEIGHT = {"table": 0.0, "ground": 0.0, "floor": 0.0, "counter": 0.0, "countertop": 0.0, "surface": 0.0,
                 "desk": 0.0, "tabletop": 0.0, "worktop": 0.0, "bench": 0.0, "shelf": 0.0, "ceiling": 1.0,
                 "sky": 1.0, "roof": 1.0}
NEAR = {"near", "nearest", "closest", "close", "next", "touching", "touches", "touch", "against", "by",
        "rests", "resting", "sits", "sitting", "stands", "standing", "meets", "meeting", "contacts",
        "pointing", "points", "facing", "faces", "toward", "towards", "at", "on", "nearer", "closer"}
FAR = {"far", "farther", "farthest", "further", "away", "opposite", "distant", "remote"}
ABOVE = {"above", "over", "atop"}
BELOW = {"below", "under", "beneath", "underneath"}
SMALL_STEP = {"little", "slightly", "slight", "just", "bit", "touch", "fraction", "few", "right", "tad",
              "somewhat", "inch", "centimeter", "centimeters", "cm", "immediately", "barely"}
LARGE_STEP = {"well", "far", "way", "much", "lot", "considerably", "significantly"}
FRACTIONS = {"half": 0.5, "third": 1 / 3, "thirds": 1 / 3, "quarter": 0.25, "quarters": 0.25, "fifth": 0.2,
             "fifths": 0.2}
COUNTS = {"a": 1, "one": 1, "two": 2, "three": 3, "four": 4}
LABEL_LIKE = {"label", "sticker", "tag", "barcode", "logo", "writing", "text", "print", "date", "price"}
LOCATIVE = {"on", "at", "near", "by", "off", "of", "from", "along", "under", "underneath", "beneath", "across",
            "around", "printed", "stuck"}
DETS = {"the", "its", "this", "that", "a", "an", "it", "bottle", "bottles", "bleach", "cleanser", "my", "your",
        "very", "little", "s", "is", "where"}

# ---------------------------------------------------------------- grammar words

NEGATORS = {"not", "never", "no", "nothing", "nowhere", "without", "avoid", "avoiding", "avoids", "avoided", "except", "excluding",
            "excepting", "leave", "leaves", "leaving", "spare", "skip", "nor", "neither", "refrain", "besides"}
NEG_PAIRS = {("other", "than"), ("rather", "than"), ("instead", "of"), ("apart", "from"), ("clear", "of"),
             ("free", "of"), ("away", "from"), ("aside", "from")}
OFF_HOLDERS = {"keep", "keeps", "stay", "stays", "hands", "hand", "fingers", "finger", "get", "paws", "grip"}
FREE_STATE = {"free", "clear", "accessible", "reachable", "exposed", "uncovered", "untouched", "unobstructed",
              "available", "visible", "readable", "alone", "mine", "reserved", "occupied", "taken",
              "sticky", "wet", "slippery", "dirty", "greasy", "oily", "hot", "leaking", "leaky", "cracked",
              "damaged", "broken", "loose", "fragile", "sharp", "messy", "slimy", "filthy", "sore", "stays", "stay",
              "remains", "remain", "limits", "bounds"}
CONTACT = {"touch", "touched", "touching", "cover", "covered", "covering", "block", "blocked", "blocking", "grab",
           "grabbed", "hold", "held", "grip", "gripped", "grasp", "grasped", "obstruct", "obstructed", "hide",
           "hidden", "squeeze", "squeezed", "use", "used", "take", "taken", "get", "put"}
WANTED_PARTICIPLE = {"grabbed", "held", "gripped", "grasped", "used", "taken", "picked", "lifted", "supported",
                     "chosen", "selected", "preferred", "favoured", "favored", "wanted", "desired", "recommended",
                     "grasp"}
ROBOT_WORDS = {"you", "your", "yours", "yourself", "robot"}
EPISTEMIC = {"think", "guess", "suppose", "believe", "reckon", "feel", "bet", "hope", "expect", "mean", "know",
             "imagine", "doubt", "wonder", "see", "said", "say", "trust", "assume"}
PREFER = {"want", "like", "love", "prefer", "rather", "need", "wish", "require", "wanted", "d"}
AUX = {"will", "would", "shall", "should", "can", "could", "might", "may", "must", "am", "have", "has", "had",
       "do", "did", "be", "been", "going", "gonna", "to", "just", "also", "then", "still", "really", "only",
       "probably", "actually", "definitely", "myself", "already", "now", "first", "usually", "always", "too"}
ACTION_VERBS = {"hold", "take", "grab", "grip", "grasp", "have", "keep", "handle", "use", "get", "open", "unscrew",
                "do", "deal", "support", "steady", "wipe", "clean", "read", "check", "peel", "dry", "refill",
                "fill", "pour", "screw", "twist", "squeeze", "put", "stick", "inspect", "look", "see", "mark",
                "touch", "catch", "remove", "spray", "stabilise", "stabilize", "reach", "carry", "balance"}
LIFT_VERBS = {"lift", "raise", "hoist", "carry", "elevate", "lifting", "raising", "lifted", "raised"}
IMPLY_CAP = {"open", "opening", "unscrew", "unscrewing", "uncap", "uncapping", "unseal", "refill", "refilling",
             "fill", "pour", "pouring", "decant"}
SPEAKER_ME_BEFORE = {"let", "lets", "allow", "allows", "enable", "enables", "for", "leaves", "leave", "help",
                     "helps", "letting"}
VERBS = (ACTION_VERBS | LIFT_VERBS | CONTACT | {"pick", "go", "goes", "lift", "is", "are", "will", "make", "grabbing",
         "holding", "taking", "gripping", "grasping", "try", "aim", "want", "need", "place", "choose", "stays"})
ELSEWHERE = {("somewhere", "else"), ("elsewhere",), ("the", "rest"), ("another", "part"), ("other", "part"),
             ("different", "part"), ("another", "spot"), ("other", "spot"), ("different", "spot"),
             ("anywhere", "else"), ("some", "other", "part")}
ANAPHORA = {("there",), ("that", "part"), ("that", "spot"), ("that", "end"), ("that", "bit"), ("that", "area"),
            ("those", "parts")}
MIRROR = {("other", "end"), ("opposite", "end"), ("far", "end"), ("other", "extreme"), ("opposite", "side")}
BREAK_WORDS = {"but", "while", "whereas", "although", "though", "since", "because", "so", "then", "and", "or",
               "when", "once", "after", "before", "until", "unless", "whilst", "however", "yet", "as"}
JOIN_WORDS = {"and", "or", "nor"}
PUNCT = {",", ".", ";", ":", "!", "?", "(", ")"}

NO_PREFERENCE = re.compile(
    r"\b(no (particular |specific |real )?preference|(do not|does not|did not) (really )?(care|mind)|"
    r"(does not|do not) matter|not (important|fussy)|any ?(way|how)|any (grasp|grip|part|side|place|spot) (is|will)"
    r"|any (grasp|grip)|whatever|whichever|however( you| is)?|up to you|your (choice|call)|either (way|is fine)"
    r"|wherever|as you (like|see fit)|anywhere is fine|anywhere)\b"
)
# "anywhere but the top" excludes the top: rewritten to "not" before the no-preference phrases are removed
EXCEPT_ANY = re.compile(r"\b(any ?(where|thing|place|part|spot|bit)|every ?(where|thing)|any (other )?part)"
                        r"( else)? (but|except( for)?|besides|other than|apart from|aside from|save)\b")

_CONTRACTIONS = [(r"\bwon't\b", "will not"), (r"\bcan't\b", "can not"), (r"\bshan't\b", "shall not"),
                 (r"\bcannot\b", "can not"), (r"n't\b", " not"), (r"\blet's\b", "let us"), (r"'ll\b", " will"),
                 (r"'m\b", " am"), (r"'ve\b", " have"), (r"'re\b", " are"), (r"'d\b", " would"), (r"'s\b", " s")]
_SPELLING = [(r"\bcentre\b", "center"), (r"\bcentres\b", "centers"), (r"\bcentimetres?\b", "centimeters"),
             (r"\bfurthest\b", "farthest"), (r"\btop ?most\b", "topmost"), (r"\bbottom ?most\b", "bottommost"),
             (r"\bupper ?most\b", "uppermost"), (r"\bmid ?point\b", "midpoint"), (r"\bmid ?section\b", "midsection"),
             (r"\bunder ?side\b", "underside"), (r"\btable ?top\b", "tabletop"), (r"\bpls\b", "please"),
             (r"\bteh\b", "the"), (r"\bhalf ?way\b", "halfway"), (r"\bmid ?way\b", "midway"),
             (r"\b(within|in) (easy |my |arm s )?reach\b", "reachable")]


def normalize(text: str) -> str:
    t = (text or "").lower()
    t = t.replace("\u2019", "'").replace("\u2018", "'").replace("`", "'")
    t = re.sub(r"[\u2014\u2013]|--", " ; ", t)
    t = re.sub(r"(?<=[a-z])-(?=[a-z])", " ", t)
    for pat, rep in _CONTRACTIONS + _SPELLING:
        t = re.sub(pat, rep, t)
    return t


FUZZY_PARTS = sorted(w for w in PART_HEIGHT if len(w) >= 6 and w not in DET_ONLY)
KNOWN_WORDS = set(PART_HEIGHT) | NARROW_WORDS | PART_NOUNS | set(ANCHOR_HEIGHT) | {
    "bottle", "bottles", "button", "buttons", "battle", "letter", "little", "settle", "middle", "handled", "handles",
    "lowers", "lowered", "highest", "hidden", "ladder", "meddle", "riddle", "fiddle", "shoulder", "smaller",
    "cylinder", "center", "centered", "enter", "winter", "bottled", "bottoms", "opened", "opener"}


@lru_cache(maxsize=4096)
def _fuzzy(tok: str) -> str:
    """A misspelt part word ("botom", "midle", "sholder") -> the part word; anything else unchanged."""
    if len(tok) < 5 or tok in KNOWN_WORDS:
        return tok
    hit = difflib.get_close_matches(tok, FUZZY_PARTS, n=1, cutoff=0.86)
    return hit[0] if hit else tok


def _tokens(text: str) -> list[str]:
    return [_fuzzy(t) for t in re.findall(r"[a-z]+|\d+(?:\.\d+)?|%|[,.;:!?()]", text)]


# ---------------------------------------------------------------- mentions


@dataclass
class Mention:
    start: int  # token span [start, end) in the instruction's tokens
    end: int
    height: float  # 0 = table .. 1 = cap on the standing bottle
    words: str  # the words that named it
    how: str = "part"  # part | relative | implied | elsewhere | mirror | anaphora
    agent: str = "robot"  # robot | speaker
    negated: bool = False
    why: list[str] = field(default_factory=list)  # the words that made it the speaker's / excluded
    weight: float = 1.0  # vote weight: 2 after "ideally" / "preferably", 0.5 for "... is fine too", 0.25 fallback

    @property
    def excluded(self) -> bool:
        """True: the robot should keep off this place (negated, the speaker's, or it must stay free)."""
        return self.negated or self.agent == "speaker"

    @property
    def family(self) -> str:
        return "bottom" if self.height < 0.35 else ("middle" if self.height <= 0.6 else "top")

    def to_dict(self) -> dict[str, Any]:
        return {"words": self.words, "height": round(self.height, 2), "how": self.how, "agent": self.agent,
                "excluded": self.excluded, "why": self.why}


def _next_content(toks: list[str], i: int, end: int, skip: set[str]) -> int:
    while i < end and toks[i] in skip:
        i += 1
    return i


def _step(toks: list[str], i: int, lo: int) -> float:
    """Size of an above / below step from the modifier words just before position i."""
    before = set(toks[max(lo, i - 4):i])
    if before & LARGE_STEP:
        return 0.3
    if before & SMALL_STEP:
        return 0.1
    return 0.15


class _Scanner:
    """Finds the mentions of one clause toks[lo:hi] (indices into the whole instruction)."""

    def __init__(self, toks: list[str], lo: int, hi: int) -> None:
        self.toks, self.lo, self.hi = toks, lo, hi
        self.used: set[int] = set()
        self.out: list[Mention] = []

    def free(self, a: int, b: int) -> bool:
        return all(k not in self.used for k in range(a, b))

    def add(self, a: int, b: int, h: float, how: str, words_from: int | None = None) -> Mention:
        self.used.update(range(a, b))
        m = Mention(a, b, min(1.0, max(0.0, h)), " ".join(self.toks[words_from if words_from is not None else a:b]),
                    how)
        self.out.append(m)
        return m

    def target_at(self, j: int) -> tuple[float, int] | None:
        """(height, end) of a part, anchor or 'where it sits' phrase starting at j (after det words)."""
        t, hi = self.toks, self.hi
        j = _next_content(t, j, hi, DETS - {"where"})
        if j >= hi:
            return None
        if t[j] == "where" and j + 1 < hi:
            k = _next_content(t, j + 1, hi, {"it", "the", "bottle", "its", "s", "is"})
            if k < hi and t[k] in {"sits", "stands", "rests", "touches", "meets", "contacts", "is"} and \
                    all(w in {"it", "the", "bottle", "its", "s", "is"} for w in t[j + 1:k]):
                e = k + 1
                while e < hi and t[e] in {"on", "the", "table", "ground", "floor", "surface", "counter", "desk"}:
                    e += 1
                return 0.0, e
            if k < hi and t[k] in PART_HEIGHT:  # "where the cap sits"
                e = k + 1
                if e < hi and t[e] in {"sits", "is", "starts", "begins", "ends"}:
                    e += 1
                return PART_HEIGHT[t[k]], e
            return None
        if j + 1 < hi and (t[j], t[j + 1]) in SPLIT_HEIGHT:
            return SPLIT_HEIGHT[(t[j], t[j + 1])], j + 2
        if t[j] in PART_HEIGHT and t[j] not in {"low", "high", "higher", "lower"}:
            e = j + 1
            if e < hi and t[e] in PART_NOUNS:
                e += 1
            return PART_HEIGHT[t[j]], e
        if t[j] in ANCHOR_HEIGHT:
            return ANCHOR_HEIGHT[t[j]], j + 1
        if t[j] in NARROW_WORDS:
            return NARROW_HEIGHT, j + 1
        return None

    def scan(self) -> list[Mention]:
        t, lo, hi = self.toks, self.lo, self.hi
        # 1. fractions: "two thirds of the way up", "halfway up", "a third of the way down"
        for i in range(lo, hi):
            if t[i] in FRACTIONS and self.free(i, i + 1):
                cnt = COUNTS.get(t[i - 1], 1) if i > lo else 1
                frac = cnt * FRACTIONS[t[i]]
                k = i + 1
                while k < hi and k < i + 5 and t[k] in {"of", "the", "way", "its", "height", "bottle", "s"}:
                    k += 1
                if k < hi and t[k] in {"up", "down"} and 0 < frac <= 1:
                    a = i - 1 if i > lo and t[i - 1] in COUNTS else i
                    self.add(a, k + 1, frac if t[k] == "up" else 1 - frac, "relative")
        for i in range(lo, hi):  # "80% of the way up", "at 30 percent of its height"
            if re.fullmatch(r"\d+(\.\d+)?", t[i]) and i + 1 < hi and t[i + 1] in {"%", "percent"} and \
                    self.free(i, i + 2):
                v = float(t[i]) / 100.0
                k = i + 2
                while k < hi and k < i + 7 and t[k] in {"of", "the", "way", "its", "height", "bottle", "s", "it",
                                                         "from"}:
                    k += 1
                down = k < hi and t[k] == "down"
                e = k + 1 if k < hi and t[k] in {"up", "down"} else k
                if 0 <= v <= 1:
                    self.add(i, e, 1 - v if down else v, "relative")
        for i in range(lo, hi):  # "5 cm from the bottom": a small step from that end toward the middle
            if t[i] in DISTANCE_UNITS and i + 1 < hi and t[i + 1] == "from" and self.free(i, i + 2):
                tgt = self.target_at(i + 2)
                if tgt is not None:
                    h, e = tgt
                    a = i - 1 if i > lo and (re.fullmatch(r"[\d.]+", t[i - 1]) or t[i - 1] in set(COUNTS) |
                                             {"few", "couple"}) else i
                    self.add(a, e, h + 0.1 if h < 0.5 else h - 0.1, "relative")
        for i in range(lo, hi):
            if t[i] == "halfway" and self.free(i, i + 1):
                e = i + 2 if i + 1 < hi and t[i + 1] in {"up", "down", "point", "mark"} else i + 1
                if i + 2 < hi and t[i + 1] == "point":
                    e = i + 2
                self.add(i, e, 0.5, "relative")
        # 2. above / below X
        for i in range(lo, hi):
            w = t[i]
            pair = (w, t[i + 1]) if i + 1 < hi else (w, "")
            is_above = w in ABOVE or pair in {("higher", "than"), ("up", "from")}
            is_below = w in BELOW or pair in {("lower", "than"), ("down", "from")}
            if not (is_above or is_below) or not self.free(i, i + 1):
                continue
            j = i + (2 if pair in {("higher", "than"), ("up", "from"), ("lower", "than"), ("down", "from")} else 1)
            tgt = self.target_at(j)
            step = _step(t, i, lo)
            a = i
            while a - 1 >= lo and t[a - 1] in SMALL_STEP | LARGE_STEP | {"a", "few", "centimeters", "inches", "inch",
                                                                          "cm", "up", "down", "just"}:
                a -= 1
            if tgt is not None:
                h, e = tgt
                self.add(a, e, h + step if is_above else h - step, "relative")
            elif w in {"below", "underneath", "beneath"} and (j >= hi or t[j] not in {"it", "the", "this", "a"}):
                self.add(i, i + 1, 0.0, "part")  # "from below", "from underneath"
            elif w == "above" and (j >= hi or t[j] not in {"it", "the", "this", "a"}):
                self.add(i, i + 1, 1.0, "part")  # "from above"
        # 3. near / far + an anchor ("closest to the table", "farthest from the table", "pointing at the ceiling")
        for i in range(lo, hi):
            w = t[i]
            if w not in NEAR | FAR or not self.free(i, i + 1):
                continue
            j = i + 1
            while j < hi and j < i + 3 and t[j] in {"to", "from", "at", "on", "of", "off", "with", "up"}:
                j += 1
            tgt = self.target_at(j)
            if tgt is None:
                continue
            h, e = tgt
            is_anchor = _next_content(t, j, hi, DETS - {"where"}) < hi and \
                t[_next_content(t, j, hi, DETS - {"where"})] in set(ANCHOR_HEIGHT) | {"where"}
            if not is_anchor:
                continue  # "near the cap" -> the cap itself (a part mention below); "away from the cap" negates
            k = i - 1
            while k >= lo and t[k] in {"that", "which", "is", "s", "currently", "now", "just", "still", "are",
                                       "standing", "sitting", "resting", "lying", "upright", "stands", "sits"}:
                k -= 1
            if w in NEAR and k >= lo and t[k] in OBJECT_NOUNS:
                continue  # "the bottle standing on the table": where the bottle is, not a place on it
            if w in FAR:
                self.add(i, e, 1.0 - h, "relative")
            elif w in {"at", "on", "by"} and t[_next_content(t, j, hi, DETS - {"where"})] != "where" and not (
                    i > lo and t[i - 1] in {"rests", "resting", "sits", "sitting", "stands", "standing", "lies",
                                            "right", "touching", "just"}):
                continue  # "the bottle on the table", "lift it off the table": not a place on the bottle
            else:
                a = i - 1 if i > lo and t[i - 1] in {"rests", "resting", "sits", "sitting", "stands", "standing",
                                                     "right", "the", "most"} else i
                self.add(a, e, h, "relative")
        # 3b. "the end pointing up", "the side that faces down"
        for i in range(lo, hi - 1):
            if t[i] in {"pointing", "points", "point", "facing", "faces", "face"} and self.free(i, i + 2):
                if t[i + 1] in POINT_UP:
                    self.add(i, i + 2, 1.0, "relative")
                elif t[i + 1] in POINT_DOWN:
                    self.add(i, i + 2, 0.0, "relative")
        # 3c. "the bit that screws off", "the part you unscrew": the cap
        for i in range(lo, hi - 1):
            if t[i] in PART_NOUNS and self.free(i, i + 1):
                k = i + 1
                while k < hi and k < i + 4 and t[k] in {"that", "which", "you", "i", "can", "will", "would"}:
                    k += 1
                if k < hi and t[k] in {"screws", "unscrews", "unscrew", "opens", "open", "twists", "pops", "comes"} \
                        and k > i + 1:
                    e = k + 2 if k + 1 < hi and t[k + 1] in {"off", "open", "out"} else k + 1
                    self.add(i, e, 1.0, "relative")
        # 4. "where it sits" / "where it narrows" standing alone
        for i in range(lo, hi - 1):
            if t[i] == "where" and self.free(i, i + 1):
                tgt = self.target_at(i)
                if tgt is not None:
                    self.add(i, tgt[1], tgt[0], "relative")
                    continue
                k = _next_content(t, i + 1, hi, {"it", "the", "bottle", "its", "s", "is", "starts", "begins", "to",
                                                 "gets", "get", "gradually"})
                if k < hi and t[k] in NARROW_WORDS:
                    self.add(i, k + 1, NARROW_HEIGHT, "relative")
        # 5. compounds, adjective + part noun, superlatives, plain parts
        for i in range(lo, hi):
            if not self.free(i, i + 1):
                continue
            w = t[i]
            nxt = t[i + 1] if i + 1 < hi else ""
            if (w, nxt) in COMPOUNDS and self.free(i + 1, i + 2):
                if self._lift_height(i):
                    continue  # "lift it up high"
                self.add(i, i + 2, COMPOUNDS[(w, nxt)], "part")
            elif (w, nxt) in SPLIT_HEIGHT and self.free(i + 1, i + 2):
                self.add(i, i + 2, SPLIT_HEIGHT[(w, nxt)], "part")
            elif w in ADJ_HEIGHT and nxt in PART_NOUNS and self.free(i + 1, i + 2):
                self.add(i, i + 2, ADJ_HEIGHT[w], "part")
            elif w in NARROW_WORDS and (nxt in PART_NOUNS or (i > lo and t[i - 1] in {"the", "its"})):
                self.add(i, i + 2 if nxt in PART_NOUNS else i + 1, NARROW_HEIGHT, "relative")
            elif w in PART_HEIGHT:
                if w in DET_ONLY and not (i > lo and t[i - 1] in {"the", "its", "by", "at", "near"}):
                    continue
                if w in {"high", "higher", "low", "lower"} and self._lift_height(i):
                    continue  # "lift it high": how far to lift, not where to hold
                if w in LABEL_LIKE and self._located_elsewhere(i):
                    continue  # "the label near the bottom": the bottom is the place
                e = i + 2 if nxt in PART_NOUNS or nxt == "end" else i + 1
                self.add(i, e, PART_HEIGHT[w], "part")
        self.out.sort(key=lambda m: m.start)
        return self.out

    def _lift_height(self, i: int) -> bool:
        t = self.toks
        k = i - 1
        while k >= self.lo and t[k] in {"it", "up", "the", "bottle", "this", "really", "very", "quite", "a", "bit"}:
            k -= 1
        return k >= self.lo and t[k] in LIFT_VERBS

    def _located_elsewhere(self, i: int) -> bool:
        t = self.toks
        for k in range(i + 1, min(self.hi, i + 4)):
            if t[k] in LOCATIVE:
                tgt = self.target_at(k + 1)
                if tgt is not None:
                    return True
        return False


# ---------------------------------------------------------------- clauses, agents, negation


def _clauses(toks: list[str]) -> list[tuple[int, int, str]]:
    """(start, end, joiner) spans; joiner = the break word or punctuation before the clause."""
    out, start, joiner = [], 0, ""
    for i, tok in enumerate(toks):
        brk = tok in PUNCT or tok in BREAK_WORDS
        if tok == "as" and not (i + 1 < len(toks) and toks[i + 1] == "long"):
            brk = False
        if tok == "so" and i + 1 < len(toks) and toks[i + 1] in {"much", "far", "long"}:
            brk = False
        if tok == "then" and i > 0 and toks[i - 1] in {"rather", "other", "more", "less", "higher", "lower"}:
            brk = False
        if brk:
            if i > start:
                out.append((start, i, joiner))
            start, joiner = i + 1, tok
    if len(toks) > start:
        out.append((start, len(toks), joiner))
    return out


def _speaker_marker(toks: list[str], i: int, lo: int, hi: int) -> str | None:
    """'speaker' | 'robot' | None for the word at i (a change of who acts from here on)."""
    w = toks[i]
    if w in ROBOT_WORDS:
        return "robot"
    if w == "i":
        k = i + 1
        aux = []
        while k < hi and toks[k] in AUX | {"not"}:
            aux.append(toks[k])
            k += 1
        nxt = toks[k] if k < hi else ""
        if "you" in toks[i + 1:min(hi, i + 6)]:
            return None  # "I'd rather you didn't ...", "I want you to ..."
        if nxt in EPISTEMIC or (nxt in {"care", "mind"}):
            return None
        if nxt in {"need", "require", "want"} and set(aux) & {"will", "going", "gonna", "shall"}:
            return "speaker"  # "I'll need the nozzle": the speaker will use it
        if nxt in PREFER:
            after = toks[k + 1] if k + 1 < hi else ""
            if after == "to" or after in ACTION_VERBS or after == "myself":
                return "speaker"  # "I want to unscrew", "I'd rather hold the top myself"
            return None  # "I want the bottom", "I'd like it held low": a request to the robot
        if "would" in aux and nxt not in {"be"} and "like" not in aux:
            return None  # "I'd grab it by the base": advice
        return "speaker"
    if w == "me" and (i == lo or (i > lo and toks[i - 1] in SPEAKER_ME_BEFORE and (
            toks[i - 1] != "for" or (i + 1 < hi and toks[i + 1] == "to")))):
        return "speaker"
    if w in {"my", "mine", "myself"}:
        return "speaker"
    if w == "us" and i > lo and toks[i - 1] == "let":
        return None
    return None


def _negator_at(toks: list[str], i: int, lo: int) -> int:
    """Length (1 or 2) of a negator starting at i, else 0."""
    w = toks[i]
    nxt = toks[i + 1] if i + 1 < len(toks) else ""
    if (w, nxt) in NEG_PAIRS:
        return 2
    if w.startswith("zzneg"):  # "anywhere but", "anything except" (rewritten by parse_instruction)
        return 1
    if w in NEGATORS:
        if w == "no" and nxt in {"need", "problem", "worries", "rush", "matter", "preference"}:
            return 0
        return 1
    if w == "off" and any(x in OFF_HOLDERS for x in toks[max(lo, i - 3):i]):
        return 1
    if w in {"steer", "stay", "keep", "stays", "keeps"} and nxt in {"clear", "away"}:
        return 3 if i + 2 < len(toks) and toks[i + 2] in {"from", "of"} else 2
    return 0


@dataclass
class Preference:
    mentions: list[Mention] = field(default_factory=list)
    no_preference: bool = False  # an explicit "I don't care" phrase
    alternatives: bool = False  # "X or Y" between robot places
    cue_words: list[str] = field(default_factory=list)  # no-preference phrase, implied-cap verb, ...

    @property
    def wanted(self) -> list[Mention]:
        return [m for m in self.mentions if not m.excluded]

    @property
    def excluded(self) -> list[Mention]:
        return [m for m in self.mentions if m.excluded]

    @property
    def wants(self) -> list[str]:
        return list(dict.fromkeys(m.family for m in self.wanted))

    @property
    def avoids(self) -> list[str]:
        return list(dict.fromkeys(m.family for m in self.excluded))

    @property
    def words(self) -> list[str]:
        return [(("not " if m.excluded else "") + m.words) for m in self.mentions] + self.cue_words

    @property
    def target(self) -> str | None:
        """The single location family asked for, or None (none / conflicting); 'upper middle' is top."""
        fams = set(self.wants) - set(self.avoids)
        if {"top", "middle"} <= fams and "bottom" not in fams:
            return "top"
        return fams.pop() if len(fams) == 1 else None

    @property
    def conflicting(self) -> bool:
        return len(set(self.wants) - set(self.avoids) - {"middle"}) > 1


def parse_instruction(text: str) -> Preference:
    pref = Preference()
    low = normalize(text)
    shown: dict[str, str] = {}  # placeholder token -> the words it stands for (for the rationale)

    def _except(m: re.Match) -> str:
        key = "zzneg" + "abcdefghijklmnopqrstuvwxyz"[len(shown) % 26] * (1 + len(shown) // 26)
        shown[key] = " ".join(m.group(0).split())
        return f" {key} "

    low = EXCEPT_ANY.sub(_except, low)
    m = NO_PREFERENCE.search(low)
    if m:
        pref.no_preference = True
        pref.cue_words.append(m.group(0))
        low = NO_PREFERENCE.sub(" ", low)
    toks = _tokens(low)
    prev_agent, prev_neg, prev_mentions = "robot", False, []
    joiner_agent = False  # "Me: the cap. You: the base."
    fallback_from = min((i for i in range(len(toks)) for p in FALLBACK_START if tuple(toks[i:i + len(p)]) == p),
                        default=len(toks))
    for lo, hi, joiner in _clauses(toks):
        clause = toks[lo:hi]
        mentions = _Scanner(toks, lo, hi).scan()
        has_verb = any(w in VERBS for w in clause)
        markers = [(i, _speaker_marker(toks, i, lo, hi)) for i in range(lo, hi)]
        markers = [(i, a) for i, a in markers if a is not None]
        negs = []
        i = lo
        while i < hi:
            n = _negator_at(toks, i, lo)
            if n:
                negs.append((i, " ".join(shown.get(x, x) for x in toks[i:i + n])))
                i += n
            else:
                i += 1
        bare = not has_verb and not markers and not negs
        if not mentions and clause and all(w in {"me", "i", "you", "myself", "yourself", "robot"} for w in clause):
            pending = _speaker_marker(toks, lo, lo, hi) if clause[0] != "i" else "speaker"
            prev_agent, prev_neg, joiner_agent = pending or "robot", False, True
            continue
        agent0 = prev_agent if (joiner in JOIN_WORDS and not markers) or (bare and joiner in JOIN_WORDS) or (
            joiner == ":" and joiner_agent and not markers) else "robot"
        joiner_agent = False
        neg0 = prev_neg if bare and joiner in JOIN_WORDS else False
        if "mine" in clause and not any(a == "robot" for _, a in markers):
            agent0 = "speaker"
        if "yours" in clause and not any(a == "speaker" and toks[i] != "mine" for i, a in markers):
            agent0 = "robot"
            markers = [(i, a) for i, a in markers if toks[i] != "mine"]
        # anaphora / elsewhere / mirror refer to the previous place named
        ref = (prev_mentions + [m for m in mentions])
        for k in range(lo, hi):
            for pat, how in ((ANAPHORA, "anaphora"), (ELSEWHERE, "elsewhere"), (MIRROR, "mirror")):
                for p in pat:
                    if tuple(toks[k:k + len(p)]) == p and all(mm.start > k + len(p) - 1 or mm.end <= k
                                                              for mm in mentions):
                        before = [mm for mm in ref if mm.start < k]
                        tgt = None
                        if how == "mirror":
                            tail = toks[k + len(p):hi]
                            sc = _Scanner(toks, k + len(p), hi)
                            nt = sc.target_at(k + len(p) + 1) if tail and tail[0] in {"from", "to", "of", "than"} \
                                else None
                            if nt is not None:
                                tgt = Mention(k, nt[1], 1.0 - nt[0], " ".join(toks[k:nt[1]]), "mirror")
                                mentions = [mm for mm in mentions if not (mm.start >= k and mm.end <= nt[1])]
                            elif before:
                                src = before[-1]
                                tgt = Mention(k, k + len(p), 1.0 - src.height, " ".join(p), "mirror",
                                              why=[f"opposite of '{src.words}'"])
                        elif before:
                            src = before[-1]
                            tgt = Mention(k, k + len(p), src.height, " ".join(p), how, why=[f"= '{src.words}'"])
                            if how == "elsewhere":
                                tgt.negated = True
                                tgt.why.append("somewhere else")
                        if tgt is not None:
                            mentions.append(tgt)
        mentions.sort(key=lambda mm: mm.start)
        # who acts on each mention, and negation
        for mm in mentions:
            agent = agent0
            who = None
            for i, a in markers:
                if i < mm.start:
                    agent, who = a, toks[i]
            if "mine" in toks[mm.end:hi] and not any(a == "robot" for i, a in markers if i < mm.start):
                agent, who = "speaker", "mine"
            tail = toks[mm.end:hi]
            if tail[:1] == ["first"] and set(toks[lo:mm.start]) & {"hand", "pass", "give", "offer", "handing",
                                                                    "passing", "giving"}:
                agent, who = "speaker", "handed over " + mm.words + " first"  # the person takes that end
            later = [m2 for m2 in mentions if m2.start > mm.start]
            for k in range(len(tail) - 1):  # "the cap is for me", "top for me": not "grab the bottom for me"
                if tail[k:k + 2] != ["for", "me"]:
                    continue
                if k + 2 < len(tail) and tail[k + 2] == "to":  # "the lid ... for me to reach" (its object)
                    if not any(m2.start > mm.end + k for m2 in later):
                        agent, who = "speaker", "for me to"
                elif not has_verb or any(w in {"is", "s", "are"} for w in tail[:k]):
                    agent, who = "speaker", "for me"
                break
            if mm.how == "elsewhere" and agent == "speaker":  # "you take the cap; I'll hold the rest"
                mm.how, mm.negated, agent = "part", False, "robot"
                mm.why = [w for w in mm.why if w != "somewhere else"] + ["the speaker holds the rest"]
            mm.agent = agent if mm.agent == "robot" or agent == "speaker" else mm.agent
            if agent == "speaker":
                wi = max((i for i, a in markers if i < mm.start), default=None)
                said = " ".join(toks[wi:mm.start][:5]) if wi is not None else (who or "mine")
                mm.why.append(f"the speaker's part: '{said}'")
            cnt = sum(1 for i, _ in negs if i < mm.start) + (1 if neg0 else 0)
            neg_words = [w for i, w in negs if i < mm.start]
            # after the mention: a state it must keep / a reason to leave it ("stays free", "is sticky")
            nxt_start = min([m2.start for m2 in mentions if m2.start > mm.start] + [hi])
            after = toks[mm.end:nxt_start]
            state = next((w for w in after[:8] if w in FREE_STATE), None)
            if state in {"clear", "free"} and after and after[after.index(state) + 1:after.index(state) + 2] == ["of"]:
                state = None
            if state == "limits" and "off" not in after:
                state = None
            neg_after = next((k for k, w in enumerate(after) if _negator_at(after, k, 0)), None)
            contact_after = neg_after is not None and any(w in CONTACT for w in after[neg_after:neg_after + 4])
            passive = None
            if "be" in after[:4]:
                b = after.index("be")
                if b + 1 < len(after) and after[b + 1].endswith("ed") | (after[b + 1] in {"seen", "read", "done"}) \
                        and after[b + 1] not in WANTED_PARTICIPLE:
                    passive = after[b + 1]
            if mm.how == "elsewhere":
                pass
            elif cnt % 2 == 1 and mm.why[-1:] == ["the speaker holds the rest"]:
                pass
            elif cnt % 2 == 1:
                if agent == "speaker":
                    mm.agent = "robot"  # "I won't touch the cap": not the speaker's part, not asked for either
                    mm.why = [w for w in mm.why if "speaker" not in w]
                    mm.why.append("negated")
                    mm.negated = False
                    mm.how = "ignored"
                else:
                    mm.negated = True
                    mm.why.append("excluded by " + " ".join(f"'{w}'" for w in neg_words))
            elif cnt and cnt % 2 == 0:
                mm.why.append("double negation: " + " ".join(f"'{w}'" for w in neg_words))
            if agent == "speaker" and state is not None:
                k = after.index(state)
                mm.why.append(f"'{' '.join(after[k:k + 2])}'")
            if mm.how != "ignored" and agent != "speaker" and not mm.negated:
                if state is not None:
                    mm.negated = True
                    k = after.index(state)
                    phrase = " ".join(after[k:k + 2] if state in {"stays", "stay", "remains", "remain"} else
                                      after[max(0, k - 1):k + 1] if state in {"limits", "bounds"} else [state])
                    mm.why.append(f"to be left alone: '{phrase}'")
                elif contact_after:
                    mm.negated = True
                    mm.why.append(f"not to be touched: '{' '.join(after[neg_after:neg_after + 3])}'")
                elif passive is not None:
                    mm.negated = True
                    mm.why.append(f"kept free for someone else: 'be {passive}'")
        # a speaker clause that opens / unscrews / refills without naming a part keeps the cap free
        spk_start = next((i for i, a in markers if a == "speaker"), None)
        if spk_start is not None:
            rob_after = next((i for i, a in markers if a == "robot" and i > spk_start), hi)
            verb = next((toks[i] for i in range(spk_start, rob_after) if toks[i] in IMPLY_CAP), None)
            if verb and not any(spk_start <= mm.start < rob_after for mm in mentions) and not any(
                    i >= spk_start and i < rob_after for i, _ in negs):
                vi = toks.index(verb, spk_start)
                mm = Mention(vi, vi + 1, 1.0, verb, "implied", agent="speaker",
                             why=[f"the speaker's: '{verb}' needs the cap free"])
                mentions.append(mm)
        mentions = [mm for mm in mentions if mm.how != "ignored"]
        for mm in mentions:
            if mm.start >= fallback_from:
                mm.weight = 0.25
                mm.why.append("a fallback")
            elif set(clause) & PRIMARY:
                mm.weight = 2.0
            elif set(clause) & SECONDARY:
                mm.weight = 0.5
        # "the top or the bottom": alternatives
        if "or" in clause or (joiner == "or"):
            if len({mm.family for mm in mentions if not mm.excluded} |
                   ({mm.family for mm in prev_mentions if not mm.excluded} if joiner == "or" else set())) > 1:
                pref.alternatives = True
        pref.mentions.extend(mentions)
        prev_agent = next((a for i, a in reversed(markers)), agent0) if markers else agent0
        prev_neg = bool(negs) or neg0
        prev_mentions = prev_mentions + mentions
    pref.mentions.sort(key=lambda mm: mm.start)
    return pref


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
