"""The offline selector's instruction parser: an instruction -> the places on the bottle it names (mentions, each
with a height along the standing bottle), who takes each (the robot or the speaker) and which are excluded;
the rules are adadex.skills.offline's docstring, items 2 and 3, the words adadex.skills.lexicon."""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from typing import Any

import adadex.skills.lexicon as lx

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
    if before & lx.LARGE_STEP:
        return 0.3
    if before & lx.SMALL_STEP:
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
        j = _next_content(t, j, hi, lx.DETS - {"where"})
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
            if k < hi and t[k] in lx.PART_HEIGHT:  # "where the cap sits"
                e = k + 1
                if e < hi and t[e] in {"sits", "is", "starts", "begins", "ends"}:
                    e += 1
                return lx.PART_HEIGHT[t[k]], e
            return None
        if j + 1 < hi and (t[j], t[j + 1]) in lx.SPLIT_HEIGHT:
            return lx.SPLIT_HEIGHT[(t[j], t[j + 1])], j + 2
        if t[j] in lx.PART_HEIGHT and t[j] not in {"low", "high", "higher", "lower"}:
            e = j + 1
            if e < hi and t[e] in lx.PART_NOUNS:
                e += 1
            return lx.PART_HEIGHT[t[j]], e
        if t[j] in lx.ANCHOR_HEIGHT:
            return lx.ANCHOR_HEIGHT[t[j]], j + 1
        if t[j] in lx.NARROW_WORDS:
            return lx.NARROW_HEIGHT, j + 1
        return None

    def scan(self) -> list[Mention]:
        t, lo, hi = self.toks, self.lo, self.hi
        # 1. fractions: "two thirds of the way up", "halfway up", "a third of the way down"
        for i in range(lo, hi):
            if t[i] in lx.FRACTIONS and self.free(i, i + 1):
                cnt = lx.COUNTS.get(t[i - 1], 1) if i > lo else 1
                frac = cnt * lx.FRACTIONS[t[i]]
                k = i + 1
                while k < hi and k < i + 5 and t[k] in {"of", "the", "way", "its", "height", "bottle", "s"}:
                    k += 1
                if k < hi and t[k] in {"up", "down"} and 0 < frac <= 1:
                    a = i - 1 if i > lo and t[i - 1] in lx.COUNTS else i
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
            if t[i] in lx.DISTANCE_UNITS and i + 1 < hi and t[i + 1] == "from" and self.free(i, i + 2):
                tgt = self.target_at(i + 2)
                if tgt is not None:
                    h, e = tgt
                    a = i - 1 if i > lo and (re.fullmatch(r"[\d.]+", t[i - 1]) or t[i - 1] in set(lx.COUNTS) |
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
            is_above = w in lx.ABOVE or pair in {("higher", "than"), ("up", "from")}
            is_below = w in lx.BELOW or pair in {("lower", "than"), ("down", "from")}
            if not (is_above or is_below) or not self.free(i, i + 1):
                continue
            j = i + (2 if pair in {("higher", "than"), ("up", "from"), ("lower", "than"), ("down", "from")} else 1)
            tgt = self.target_at(j)
            step = _step(t, i, lo)
            a = i
            while a - 1 >= lo and t[a - 1] in lx.SMALL_STEP | lx.LARGE_STEP | {"a", "few", "centimeters", "inches", "inch",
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
            if w not in lx.NEAR | lx.FAR or not self.free(i, i + 1):
                continue
            j = i + 1
            while j < hi and j < i + 3 and t[j] in {"to", "from", "at", "on", "of", "off", "with", "up"}:
                j += 1
            tgt = self.target_at(j)
            if tgt is None:
                continue
            h, e = tgt
            is_anchor = _next_content(t, j, hi, lx.DETS - {"where"}) < hi and \
                t[_next_content(t, j, hi, lx.DETS - {"where"})] in set(lx.ANCHOR_HEIGHT) | {"where"}
            if not is_anchor:
                continue  # "near the cap" -> the cap itself (a part mention below); "away from the cap" negates
            k = i - 1
            while k >= lo and t[k] in {"that", "which", "is", "s", "currently", "now", "just", "still", "are",
                                       "standing", "sitting", "resting", "lying", "upright", "stands", "sits"}:
                k -= 1
            if w in lx.NEAR and k >= lo and t[k] in lx.OBJECT_NOUNS:
                continue  # "the bottle standing on the table": where the bottle is, not a place on it
            if w in lx.FAR:
                self.add(i, e, 1.0 - h, "relative")
            elif w in {"at", "on", "by"} and t[_next_content(t, j, hi, lx.DETS - {"where"})] != "where" and not (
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
                if t[i + 1] in lx.POINT_UP:
                    self.add(i, i + 2, 1.0, "relative")
                elif t[i + 1] in lx.POINT_DOWN:
                    self.add(i, i + 2, 0.0, "relative")
        # 3c. "the bit that screws off", "the part you unscrew": the cap
        for i in range(lo, hi - 1):
            if t[i] in lx.PART_NOUNS and self.free(i, i + 1):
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
                if k < hi and t[k] in lx.NARROW_WORDS:
                    self.add(i, k + 1, lx.NARROW_HEIGHT, "relative")
        # 5. compounds, adjective + part noun, superlatives, plain parts
        for i in range(lo, hi):
            if not self.free(i, i + 1):
                continue
            w = t[i]
            nxt = t[i + 1] if i + 1 < hi else ""
            if (w, nxt) in lx.COMPOUNDS and self.free(i + 1, i + 2):
                if self._lift_height(i):
                    continue  # "lift it up high"
                self.add(i, i + 2, lx.COMPOUNDS[(w, nxt)], "part")
            elif (w, nxt) in lx.SPLIT_HEIGHT and self.free(i + 1, i + 2):
                self.add(i, i + 2, lx.SPLIT_HEIGHT[(w, nxt)], "part")
            elif w in lx.ADJ_HEIGHT and nxt in lx.PART_NOUNS and self.free(i + 1, i + 2):
                self.add(i, i + 2, lx.ADJ_HEIGHT[w], "part")
            elif w in lx.NARROW_WORDS and (nxt in lx.PART_NOUNS or (i > lo and t[i - 1] in {"the", "its"})):
                self.add(i, i + 2 if nxt in lx.PART_NOUNS else i + 1, lx.NARROW_HEIGHT, "relative")
            elif w in lx.PART_HEIGHT:
                if w in lx.DET_ONLY and not (i > lo and t[i - 1] in {"the", "its", "by", "at", "near"}):
                    continue
                if w in {"high", "higher", "low", "lower"} and self._lift_height(i):
                    continue  # "lift it high": how far to lift, not where to hold
                if w in lx.LABEL_LIKE and self._located_elsewhere(i):
                    continue  # "the label near the bottom": the bottom is the place
                e = i + 2 if nxt in lx.PART_NOUNS or nxt == "end" else i + 1
                self.add(i, e, lx.PART_HEIGHT[w], "part")
        self.out.sort(key=lambda m: m.start)
        return self.out

    def _lift_height(self, i: int) -> bool:
        t = self.toks
        k = i - 1
        while k >= self.lo and t[k] in {"it", "up", "the", "bottle", "this", "really", "very", "quite", "a", "bit"}:
            k -= 1
        return k >= self.lo and t[k] in lx.LIFT_VERBS

    def _located_elsewhere(self, i: int) -> bool:
        t = self.toks
        for k in range(i + 1, min(self.hi, i + 4)):
            if t[k] in lx.LOCATIVE:
                tgt = self.target_at(k + 1)
                if tgt is not None:
                    return True
        return False


# ---------------------------------------------------------------- clauses, agents, negation


def _clauses(toks: list[str]) -> list[tuple[int, int, str]]:
    """(start, end, joiner) spans; joiner = the break word or punctuation before the clause."""
    out, start, joiner = [], 0, ""
    for i, tok in enumerate(toks):
        brk = tok in lx.PUNCT or tok in lx.BREAK_WORDS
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
    if w in lx.ROBOT_WORDS:
        return "robot"
    if w == "i":
        k = i + 1
        aux = []
        while k < hi and toks[k] in lx.AUX | {"not"}:
            aux.append(toks[k])
            k += 1
        nxt = toks[k] if k < hi else ""
        if "you" in toks[i + 1:min(hi, i + 6)]:
            return None  # "I'd rather you didn't ...", "I want you to ..."
        if nxt in lx.EPISTEMIC or (nxt in {"care", "mind"}):
            return None
        if nxt in {"need", "require", "want"} and set(aux) & {"will", "going", "gonna", "shall"}:
            return "speaker"  # "I'll need the nozzle": the speaker will use it
        if nxt in lx.PREFER:
            after = toks[k + 1] if k + 1 < hi else ""
            if after == "to" or after in lx.ACTION_VERBS or after == "myself":
                return "speaker"  # "I want to unscrew", "I'd rather hold the top myself"
            return None  # "I want the bottom", "I'd like it held low": a request to the robot
        if "would" in aux and nxt not in {"be"} and "like" not in aux:
            return None  # "I'd grab it by the base": advice
        return "speaker"
    if w == "me" and (i == lo or (i > lo and toks[i - 1] in lx.SPEAKER_ME_BEFORE and (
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
    if (w, nxt) in lx.NEG_PAIRS:
        return 2
    if w.startswith("zzneg"):  # "anywhere but", "anything except" (rewritten by parse_instruction)
        return 1
    if w in lx.NEGATORS:
        if w == "no" and nxt in {"need", "problem", "worries", "rush", "matter", "preference"}:
            return 0
        return 1
    if w == "off" and any(x in lx.OFF_HOLDERS for x in toks[max(lo, i - 3):i]):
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
    low = lx.normalize(text)
    shown: dict[str, str] = {}  # placeholder token -> the words it stands for (for the rationale)

    def _except(m: re.Match) -> str:
        key = "zzneg" + "abcdefghijklmnopqrstuvwxyz"[len(shown) % 26] * (1 + len(shown) // 26)
        shown[key] = " ".join(m.group(0).split())
        return f" {key} "

    low = lx.EXCEPT_ANY.sub(_except, low)
    m = lx.NO_PREFERENCE.search(low)
    if m:
        pref.no_preference = True
        pref.cue_words.append(m.group(0))
        low = lx.NO_PREFERENCE.sub(" ", low)
    toks = lx.tokens(low)
    prev_agent, prev_neg, prev_mentions = "robot", False, []
    joiner_agent = False  # "Me: the cap. You: the base."
    fallback_from = min((i for i in range(len(toks)) for p in lx.FALLBACK_START if tuple(toks[i:i + len(p)]) == p),
                        default=len(toks))
    for lo, hi, joiner in _clauses(toks):
        clause = toks[lo:hi]
        mentions = _Scanner(toks, lo, hi).scan()
        has_verb = any(w in lx.VERBS for w in clause)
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
        agent0 = prev_agent if (joiner in lx.JOIN_WORDS and not markers) or (bare and joiner in lx.JOIN_WORDS) or (
            joiner == ":" and joiner_agent and not markers) else "robot"
        joiner_agent = False
        neg0 = prev_neg if bare and joiner in lx.JOIN_WORDS else False
        if "mine" in clause and not any(a == "robot" for _, a in markers):
            agent0 = "speaker"
        if "yours" in clause and not any(a == "speaker" and toks[i] != "mine" for i, a in markers):
            agent0 = "robot"
            markers = [(i, a) for i, a in markers if toks[i] != "mine"]
        # anaphora / elsewhere / mirror refer to the previous place named
        ref = (prev_mentions + [m for m in mentions])
        for k in range(lo, hi):
            for pat, how in ((lx.ANAPHORA, "anaphora"), (lx.ELSEWHERE, "elsewhere"), (lx.MIRROR, "mirror")):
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
            state = next((w for w in after[:8] if w in lx.FREE_STATE), None)
            if state in {"clear", "free"} and after and after[after.index(state) + 1:after.index(state) + 2] == ["of"]:
                state = None
            if state == "limits" and "off" not in after:
                state = None
            neg_after = next((k for k, w in enumerate(after) if _negator_at(after, k, 0)), None)
            contact_after = neg_after is not None and any(w in lx.CONTACT for w in after[neg_after:neg_after + 4])
            passive = None
            if "be" in after[:4]:
                b = after.index("be")
                if b + 1 < len(after) and after[b + 1].endswith("ed") | (after[b + 1] in {"seen", "read", "done"}) \
                        and after[b + 1] not in lx.WANTED_PARTICIPLE:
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
            verb = next((toks[i] for i in range(spk_start, rob_after) if toks[i] in lx.IMPLY_CAP), None)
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
            elif set(clause) & lx.PRIMARY:
                mm.weight = 2.0
            elif set(clause) & lx.SECONDARY:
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

