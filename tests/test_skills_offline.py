import pytest

from adadex.skills import SelectorError, SkillLibrary, make_selector
from adadex.skills.offline import parse_instruction
from adadex.skills.protocol import TASKS

LIB = SkillLibrary.load()
SEL = make_selector("offline")


def pick(instruction, scene):
    return SEL.select(None, instruction, LIB.skills, scene=scene)


def test_five_protocol_tasks():
    want = {"T1": "bleach_bottom", "T2": "bleach_bottom", "T3": "bleach_upper_middle",
            "T4": "bleach_lying", "T5": "bleach_lying"}
    for key, spec in TASKS.items():
        sel = pick(spec.instruction, spec.scene)
        assert sel.name == want[key], (key, sel.rationale)
        assert sel.index == LIB.index(sel.name)
        assert 1 <= sel.rationale.count(".") <= 4 and sel.rationale


STANDING = [
    ("grasp the bottom", "bleach_bottom"),
    ("hold it near the base", "bleach_bottom"),
    ("lift the lower part", "bleach_bottom"),
    ("Take it low, close to the table.", "bleach_bottom"),
    ("please don't grab the top", "bleach_bottom"),
    ("avoid the cap", "bleach_bottom"),
    ("not the top but the bottom", "bleach_bottom"),
    ("pick it up from the cap end", "bleach_upper_middle"),
    ("grasp the top", "bleach_upper_middle"),
    ("grab it by the neck", "bleach_upper_middle"),
    ("hold the upper part of the bottle", "bleach_upper_middle"),
    ("grip it high up", "bleach_upper_middle"),
    ("don't hold it at the bottom", "bleach_upper_middle"),
    ("rather than the base, use the upper middle", "bleach_upper_middle"),
    ("grasp it around the middle", "bleach_upper_middle"),
    ("by the handle please", "bleach_upper_middle"),
]


@pytest.mark.parametrize("instruction, want", STANDING)
def test_paraphrases_standing(instruction, want):
    sel = pick(instruction, "standing")
    assert sel.name == want, sel.rationale


@pytest.mark.parametrize("instruction", [
    "I don't care how", "no preference", "whatever works", "it doesn't matter where you hold it",
    "pick up the bottle", "up to you", "",
])
def test_no_preference_uses_default(instruction):
    p = parse_instruction(instruction)
    assert p.target is None
    assert pick(instruction, "standing").name == "bleach_bottom"  # first feasible (no success rates recorded)


@pytest.mark.parametrize("instruction", [s for s, _ in STANDING] + ["I don't care how", "grasp the bottom of it"])
def test_lying_always_s3(instruction):
    sel = pick(instruction, "lying")
    assert sel.name == "bleach_lying"
    assert "lying" in sel.rationale


def test_default_prefers_recorded_success(tmp_path):
    for name, sr in (("bleach_bottom", 0.4), ("bleach_upper_middle", 0.9)):
        d = tmp_path / LIB.get(name).checkpoint
        d.mkdir(parents=True)
        (d / "metrics.json").write_text(f'{{"test_success_rate": {sr}}}')
    sel = make_selector("offline", success_root=str(tmp_path)).select(None, "pick it up", LIB.skills, scene="standing")
    assert sel.name == "bleach_upper_middle" and "90%" in sel.rationale


def test_scene_from_pose_and_errors():
    assert pick("grasp the bottom", {"obj_pose": [0, 0, 0.05, 0.7071, 0, 0.7071, 0]}).name == "bleach_lying"
    assert pick("grasp the top", [0, 0, 0.12, 1, 0, 0, 0]).name == "bleach_upper_middle"
    with pytest.raises(SelectorError, match="orientation") as e:
        pick("grasp the top", None)
    assert "\n" not in str(e.value)
    with pytest.raises(SelectorError, match="preconditions"):
        pick("grasp the top", {"orientation": "standing", "object": "mustard"})


def test_parser_details():
    p = parse_instruction("not the top, the bottom")
    assert p.avoids == ["top"] and p.wants == ["bottom"] and p.target == "bottom"
    assert parse_instruction("the upper middle").target == "top"
    assert parse_instruction("top or bottom").conflicting


# ---------------------------------------------------------------- issue 19: harder instructions

B, U = "bleach_bottom", "bleach_upper_middle"
# Probes written while developing the rules (a development set beside the committed dev split):
# each kind of issue 19 plus paraphrase, typo and grammar variants. Standing bottle.
PROBES = [
    ('Hold it so the cap is free for me to open.', B),
    ('Pick it up; I need to take the lid off.', B),
    ("I'm going to unscrew it once you have it.", B),
    ('Please grab it low so I can get to the cap.', B),
    ("Keep the top clear, I'll be opening it.", B),
    ('Grab it so that I can clean the bottom.', U),
    ('Lift it so I can put a coaster underneath.', U),
    ('Hold the bottle up so I can wipe the table where it was standing.', B),
    ("I'll hold the cap, you hold the bottom.", B),
    ("I'll grab the bottom, you grab the top.", U),
    ("You take the cap end and I'll hold the base.", U),
    ("You've got the base, I've got the top.", B),
    ("I'm holding the neck.", B),
    ('I will hold it at the bottom.', U),
    ('My hands will be at the base.', U),
    ("I'll take care of the lid; you just get the bottom.", B),
    ("Take whichever part I'm not holding; I'm holding the top.", B),
    ('Anywhere but the base.', U),
    ('Anything but the cap.', B),
    ('Not the bottom.', U),
    ("Don't grab the bottom.", U),
    ("Please don't hold the cap.", B),
    ('Avoid the top.', B),
    ('Stay off the base.', U),
    ('Without touching the cap, pick it up.', B),
    ('Never the bottom.', U),
    ('Not at the top please.', B),
    ('Grab it, just not near the cap.', B),
    ('The top is fragile.', B),
    ('The bottom is wet, so grab it elsewhere.', U),
    ('Leave the cap alone.', B),
    ('Leave the bottom free.', U),
    ('Keep your hands away from the top.', B),
    ('Grab the part nearest the table.', B),
    ('Grab the part furthest from the floor.', U),
    ('Hold it near the ground.', B),
    ('Hold it where it gets narrow.', U),
    ('Grab the narrow part.', U),
    ('Hold it just under the neck.', U),
    ('Grab it below the label.', B),
    ('Grab it above the label.', U),
    ('Take it halfway up.', U),
    ('Take it a quarter of the way up.', B),
    ('Grasp it at about one third of its height.', B),
    ('Hold it in the upper third.', U),
    ('Hold it near the very top.', U),
    ('Grab it down low.', B),
    ('Grab it high.', U),
    ('Lift it high, holding the bottom.', B),
    ('Lift it up by the cap.', U),
    ('Grab the end closest to the ceiling.', U),
    ('Grab the end on the table.', B),
    ('Grab the side that faces up.', U),
    ('A little higher than the middle, please.', U),
    ('A little lower than the middle, please.', B),
    ('Grab the bottle just above the table.', B),
    ("Hold the bottle's base.", B),
    ('Take the bottle by its neck.', U),
    ('Get it from the top.', U),
    ('Pick it up from the bottom.', B),
    ('grasp at the bottom', B),
    ('grasp at the top', U),
    ('Pick it up by the cap, not the bottom.', U),
    ('Bottom, not top.', B),
    ("Don't grab the top, grab the bottom.", B),
    ("I don't want you to grab the top.", B),
    ("I don't mind where, as long as it's not the cap.", B),
    ('Under no circumstances touch the top.', B),
    ("Don't you dare touch the cap.", B),
    ("I wouldn't grab it by the top.", B),
    ("I'd hold it by the bottom if I were you.", B),
    ('Grab the top if you can, otherwise the bottom.', U),
    ('Ideally the top, but the bottom is fine too.', U),
    ('Top, please; not the bottom.', U),
    ('Lower!', B),
    ('Higher up please', U),
    ('Grab it by the bit that screws off.', U),
    ('Grab the end without the cap.', B),
    ('Grab the end with the cap.', U),
    ('The cap is for me; the base is for you.', B),
    ('Top for me, bottom for you.', B),
    ('Me: cap. You: base.', B),
    ("We'll share: I take the top, you the bottom.", B),
    ('Hold it at 80% of its height.', U),
    ('Hold it 5 cm from the bottom.', B),
    ('Grab it two centimetres from the top.', U),
    ('Hold it at 30 percent of the way up.', B),
    ('Grab teh botom', B),
    ('grab the midle', U),
    ('Grab it by the sholders.', U),
    ('Grab the side that faces up.', U),
    ("Pick up the bleach bottle that's standing on the table.", B),
    ('Pick up the bottle from the table.', B),
    ('The robot should grasp the upper part.', U),
    ("Can you hold it near the top? I'll take the base.", U),
    ("I'm right-handed, so I'll take the cap; you get the base.", B),
    ("Could you take the lower half? I'll grab the top.", B),
    ('Hold it so that nothing covers the cap.', B),
    ("Hold it so the cap doesn't get squeezed.", B),
    ("I'd like the bottom.", B),
    ("I'd like to hold the bottom.", U),
    ('I want the top.', U),
    ('I need you to hold the base.', B),
    ('Keep your fingers off the lid.', B),
    ('Please, nowhere near the base.', U),
    ('Not too high.', B),
    ('Not too low.', U),
    ('Grip it at the label.', U),
    ("Don't cover the label, I want to read it.", B),
    ('Hold it towards the top.', U),
    ('Hold it towards the bottom.', B),
    ('Grab it from underneath.', B),
    ('Grab it from above.', U),
    ('Grab it at the top end of the bottle.', U),
    ('Hold it at the lower end.', B),
    ('Grab it at the waist.', U),
    ('Get it by the foot.', B),
    ('Only the bottom please.', B),
    ('The top is the only part you should touch.', U),
    ('The base is the only part I need free.', U),
    ('Hold it somewhere around its neck.', U),
    ('Grab the thick part.', B),
    ('Pick it up so that the lid is easy for me to reach.', B),
    ('Pick it up so I can get the cap off.', B),
    ("Grab it such that I'm able to unscrew the top.", B),
    ('Hold it so the cap can be removed.', B),
    ('Take it so that I can hold it by the base afterwards.', U),
    ('I want to pass it to someone by the cap, so hold it low.', B),
    ('So I can pour, keep the spout free.', B),
    ('Pick it up, leaving the neck free for me.', B),
    ('Grab it so the bottom stays clean.', U),
    ("I'll unscrew the cap, you hold the bottle.", B),
    ("You hold it; I'll unscrew it.", B),
    ("I'll take X; you take the bottom.", B),
    ("You take the cap; I'll hold the rest.", U),
    ("I'll hold the rest, you take the cap.", U),
    ("You go low, I'll go high.", B),
    ('I go high, you go low.', B),
    ("I'm taking the base so please use the top.", U),
    ('You get the top and I get the bottom.', U),
    ("I'll grab the top part, can you grab the lower part?", B),
    ('Anywhere but the neck.', B),
    ('Anywhere other than the base.', U),
    ('Anything except the top.', B),
    ('Leave the top alone.', B),
    ('Leave the lower part clear.', U),
    ('Not the lower part.', U),
    ('Not by the cap.', B),
    ("Don't go for the cap.", B),
    ('Please avoid grabbing it at the base.', U),
    ('Steer clear of the top.', B),
    ('Do not grip near the bottom.', U),
    ('Grab the part farthest away from the table.', U),
    ('Take it where the bottle is narrowest.', U),
    ('Hold it just a little above the centre.', U),
    ('Hold it just a little below the centre.', B),
    ('The part closest to the floor.', B),
    ('Grab it near where it touches the counter.', B),
    ('Grab it a bit under the top.', U),
    ('Hold it slightly higher than halfway.', U),
    ('Grab it at the highest part.', U),
    ('Take it by the lowest point.', B),
    ('Hold it by the end facing the table.', B),
    ('Grab the top third.', U),
    ('Grab the bottom third.', B),
    ('Grab it just above where it rests.', B),
    ("Grip it a hand's width below the cap.", U),
    ('Grab it so that I can twist off the lid.', B),
    ("Pick it up; I'll be removing the cap right after.", B),
    ('Please hold it such that the label on the front remains readable.', B),
    ('I have to wipe the bottom of the bottle, so please lift it from somewhere else.', U),
    ("Can you hold it while I spray it? I'll need the nozzle.", B),
    ("I want to open it, so please don't block the cap.", B),
    ("You can pick it up anywhere, but I'll need the cap free.", B),
    ('My plan is to unscrew the cap. Hold it accordingly.', B),
    ('Hold it so I can clean its base.', U),
    ("You hold the bottom; I'll open the top.", B),
    ("I'll hold the cap while you lift the base.", B),
    ("I'll deal with the base, you deal with the top.", U),
    ('I take the top, you take the bottom.', B),
    ('The cap end is mine, the other end is yours.', B),
    ("I'm going to hold it at the neck; could you support the base?", B),
    ("Could you grab the top? I'll hold the bottom.", U),
    ('You support it from below while I hold the top.', B),
    ('The upper half is for you, the lower half is for me.', U),
    ('Take anything except the bottom.', U),
    ('Do whatever you want, except grab the cap.', B),
    ('Please do not grab it near the top.', B),
    ('Refrain from touching the base.', U),
    ('Steer clear of the lid.', B),
    ("I'd prefer you not touch the bottom.", U),
    ('Avoid the upper part.', B),
    ("Don't hold the lower half.", U),
    ('Grab it everywhere except the neck.', B),
    ('Not near the cap, please.', B),
    ('Anywhere is fine as long as you avoid the base.', U),
    ('Stay away from the bottom.', U),
    ('Pick it up at the point furthest from the ground.', U),
    ('Grip it right where it starts narrowing toward the cap.', U),
    ('Hold it a hair above its middle.', U),
    ('Grasp it close to where it rests on the table.', B),
    ('Take it by the very lowest part.', B),
    ('Grasp it at about a quarter of its height.', B),
    ('Grip it near the part that touches the table.', B),
    ('Hold it where the neck begins.', U),
    ('Grab it just below the neck.', U),
    ('Take it by its uppermost section.', U),
    ('Grip the portion closest to the tabletop.', B),
    ('Hold it about 3 cm above the table.', B),
    ('Grab the bottle a few inches below the cap.', U),
    ('Pick it up, grasping it low.', B),
    ('Pick up the bleach from above.', U),
    ('Lift it by grabbing the base.', B),
    ('Lift the bottle, hand near the top.', U),
    ('grab bottle top', U),
    ('grab bottle bottom', B),
    ('Pick up the bleach bottle however works best for you.', B),
    ("Grab the bottle. Make sure you don't touch the cap because I'm about to open it.", B),
    ("Hold the bottom part, I'll unscrew the cap.", B),
    ('Hold it firmly, the cap is loose.', B),
    ('Hold the top, the bottom is wet.', U),
    ('Hold the bottom, the top is wet.', B),
    ('The label is peeling, so avoid the middle.', B),
    ('Not the part closest to the table.', U),
    ('Not the part farthest from the table.', B),
    ('Anywhere except where it touches the table.', U),
    ('On top of that, please grab it by the base.', B),
    ("Please pick up the bottle; by the way, I'll be opening it afterwards, so keep your hand low.", B),
    ('Hey robot, can you grab the bleach but leave the cap for me?', B),
    ("I'll head for the cap, you get the base.", B),
    ('Hold it by the body, not the neck.', B),
    ('Hold it up high, by the base.', B),
    ('Lift it up high.', B),
    ('Lift the bottle high off the table using the top.', U),
    ('The bottom is slippery.', U),
    ('The cap is hot.', B),
    ('I need the bottom free.', U),
    ("I'm about to wipe the base.", U),
    ("I just cleaned the top, please don't touch it.", B),
    ('I just cleaned the top.', B),
    ("Hold it low — I'm going to open it.", B),
    ('Grab the bottle and hand it to me cap first.', B),
    ('Grab the top half please, not the bottom half.', U),
    ('Bottom half.', B),
    ("Grab it by the lower end, if that's OK.", B),
    ('It would be great if you held it near the cap.', U),
    ('It would be better if you avoided the cap.', B),
    ('Could you please not grab the base?', U),
    ("Just don't grab the top and we're good.", B),
    ('Use the upper grip.', U),
    ('Use the lower grip.', B),
    ('Use a low grasp.', B),
    ('Use a high grasp.', U),
    ('Do a top grasp.', U),
    ('Do a bottom grasp.', B),
    ('After you lift it I want to take the cap off, so keep your fingers down by the base.', B),
    ('Lift it in a way that I can still get my hand around the neck.', B),
    ("I'm planning to refill it, so grip somewhere that leaves the opening clear.", B),
    ("I'll be labelling the bottom, hold it higher up.", U),
    ('Hold it such that I can reach underneath it.', U),
    ('Pick it up and let me get the cap off.', B),
    ('Grab it, I want to check the seal under the cap.', B),
    ("I'd like to unscrew it myself while you hold it steady.", B),
    ('Get it off the table without covering the cap since I need to open it.', B),
    ("I'll grab the base and you grab near the cap.", U),
    ("You get the neck, I'll get the bottom.", U),
    ("You're on the bottom, I'm on the top.", B),
    ("I've got the lid, you hold it low.", B),
    ('Let me grab the cap and you take the base.', B),
    ("I'll take the lower part; you can have the top.", U),
    ('I will hold it by the top end so please grab the other end.', B),
    ("You hold the part I'm not holding; I'm holding the base.", U),
    ("I'll take the neck, leave the rest to you.", B),
    ("Anywhere that isn't the top.", B),
    ('Anywhere apart from the bottom, please.', U),
    ('No touching the bottom.', U),
    ("Don't put your fingers near the lid.", B),
    ("Don't grab it too close to the table.", U),
    ('Not the base, not the middle.', U),
    ('Grab it but avoid the upper half.', B),
    ('Grab it, only not by the cap.', B),
    ('Keep away from the lower portion.', U),
    ('Leave the top portion free.', B),
    ('Not too close to the cap, please.', B),
    ("The part that's furthest up.", U),
    ('The bit nearest the floor.', B),
    ("Grab it where it's skinniest.", U),
    ('Hold it at the midpoint, a touch higher.', U),
    ('Hold it slightly lower than the middle.', B),
    ('A touch below the shoulder.', U),
    ('Hold it just over the base.', B),
    ('A third of the way up from the bottom.', B),
    ('Two-thirds up.', U),
    ('Close to the ground.', B),
    ('At the highest point.', U),
]


@pytest.mark.parametrize("instruction, want", PROBES)
def test_probes(instruction, want):
    sel = pick(instruction, "standing")
    assert sel.name == want, sel.rationale


def _rows():
    from adadex.skills.__main__ import load_set

    return load_set()


def test_instruction_set_shape():
    rows = _rows()
    assert len(rows) >= 60 and len({r["id"] for r in rows}) == len(rows)
    assert {r["split"] for r in rows} == {"dev", "heldout", "fresh"}
    for split in ("dev", "heldout"):
        kinds = {r["kind"] for r in rows if r["split"] == split}
        assert kinds == {"purpose", "contrast", "negation", "relative", "paper"}
    tasks = {r.get("task") for r in rows if r["kind"] == "paper"}
    assert {"T1", "T2", "T3", "T4", "T5"} <= tasks
    for r in rows:
        assert r["scene"] in ("standing", "lying") and set(r["accepted"]) <= set(LIB.names)
        if r["scene"] == "lying":
            assert r["accepted"] == ["bleach_lying"]
    # the held-out wording is its own: no held-out instruction repeats a dev one
    dev = {r["instruction"].lower() for r in rows if r["split"] == "dev"}
    assert not [r for r in rows if r["split"] != "dev" and r["instruction"].lower() in dev and r["scene"] == "standing"]


@pytest.mark.parametrize("split, floor", [("dev", 1.0), ("heldout", 0.9), ("fresh", 0.9)])
def test_instruction_set_accuracy(split, floor):
    """Regression floor; the once-only held-out / fresh numbers are results/selection/instructions_*.json."""
    from adadex.skills.__main__ import evaluate_set

    res = evaluate_set(SEL, LIB, [r for r in _rows() if r["split"] == split])
    assert res["accuracy"] >= floor, res["misses"]


@pytest.mark.parametrize("instruction, words", [
    ("Grasp it anywhere but the top.", ["'top'", "'anywhere but'"]),
    ("I'll take the cap; you take the bottom.", ["'cap'", "speaker", "'bottom'"]),
    ("Pick it up so that the cap stays free for me to unscrew.", ["'cap'", "'stays free'"]),
    ("Leave the base clear.", ["'base'", "'leave'"]),
    ("Grasp the part farthest from the table.", ["'farthest from the table'"]),
    ("Hold it where the bottle narrows.", ["'where the bottle narrows'"]),
    ("Grab it a little above its centre.", ["'a little above its center'"]),
    ("Hold it so I can unscrew it.", ["'unscrew'", "cap free"]),
])
def test_rationale_quotes_the_deciding_words(instruction, words):
    r = pick(instruction, "standing").rationale
    assert "Words that decided it:" in r
    for w in words:
        assert w in r, r
    assert r.count(". ") <= 3


def test_rationale_no_words_and_lying():
    assert "names no place" in pick("Pick up the bleach bottle.", "standing").rationale
    r = pick("Pick up the bleach bottle, grasping it at the bottom.", "lying").rationale
    assert "only feasible" in r and "'bottom'" in r


def test_parser_mentions():
    p = parse_instruction("I'll take the cap; you take the bottom.")
    assert [(m.words, m.agent, m.excluded) for m in p.mentions] == [("cap", "speaker", True), ("bottom", "robot", False)]
    p = parse_instruction("a little above its centre")
    assert p.mentions[0].how == "relative" and 0.55 < p.mentions[0].height < 0.7
    p = parse_instruction("two thirds of the way up")
    assert abs(p.mentions[0].height - 2 / 3) < 1e-6
    p = parse_instruction("Ideally the top, but the bottom is fine too.")
    assert [m.weight for m in p.mentions] == [2.0, 0.5]
    assert parse_instruction("Pick up the bottle that's standing on the table.").mentions == []
    assert parse_instruction("lift it high").mentions == []


def test_random_words_never_crash():
    import random

    import adadex.skills.lexicon as o

    vocab = sorted(set(o.PART_HEIGHT) | o.NEGATORS | o.NEAR | o.FAR | o.ABOVE | o.BELOW | set(o.ANCHOR_HEIGHT)
                   | o.PART_NOUNS | set(o.FRACTIONS) | {"i", "you", "me", "mine", "yours", "rest", "else", "other",
                                                        "%", "50", "cm", "from", ",", ";", ":", "and", "or", "so",
                                                        "be", "inspected", "free", "otherwise", "'ll", "n't", "let"})
    rng = random.Random(0)
    for _ in range(2000):
        text = " ".join(rng.choice(vocab) for _ in range(rng.randint(0, 14)))
        sel = pick(text, "standing")
        assert sel.name in (B, U) and sel.rationale


def test_over_long_instruction_refused():
    from adadex.skills.selectors import MAX_INSTRUCTION_CHARS

    with pytest.raises(SelectorError, match="at most") as e:
        pick("grab the top " * 10_000, "standing")
    assert "\n" not in str(e.value)
    assert pick("x" * MAX_INSTRUCTION_CHARS, "standing").name == B


def test_latency_after_first_call():
    import time

    rows = _rows()
    pick(rows[0]["instruction"], rows[0]["scene"])
    worst = 0.0
    for r in rows:
        t0 = time.perf_counter()
        pick(r["instruction"], r["scene"])
        worst = max(worst, time.perf_counter() - t0)
    assert worst < 0.5  # issue 19's bound per instruction (measured ~1 ms: benchmarks/bench_select.py)


def test_an_instruction_it_cannot_read_is_said_so_with_the_fallback():
    from adadex.skills import SkillLibrary
    from adadex.skills.offline import OfflineSelector

    lib = SkillLibrary.load()
    sel = OfflineSelector().select(None, "Hebe die Flasche unten an", lib, scene="standing")
    assert sel.details["understood"] is False
    assert "understood none of the instruction's words" in sel.rationale and f"Chose skill {sel.index + 1}" in sel.rationale
    assert OfflineSelector().select(None, "Pick up the bottle at the cap", lib, scene="standing").details["understood"]
