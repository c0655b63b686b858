"""The offline selector's lexicon: the words it knows (places on a bottle, heights, grammar words) and the
normalisation and tokenisation of an instruction (adadex.skills.instruction parses it, offline decides)."""

from __future__ import annotations

import difflib
import re
from functools import lru_cache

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


def tokens(text: str) -> list[str]:
    return [_fuzzy(t) for t in re.findall(r"[a-z]+|\d+(?:\.\d+)?|%|[,.;:!?()]", text)]

