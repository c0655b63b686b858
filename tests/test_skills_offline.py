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
