import json
import socket

import numpy as np
import pytest

from adadex.skills import RandomSelector, SelectorError, SkillLibrary, make_selector
from adadex.skills.protocol import TASKS
from adadex.skills.vlm import VLMConfig, VLMSelector, parse_reply

LIB = SkillLibrary.load()


@pytest.fixture
def server(skills_fakes):
    with skills_fakes.FakeVLMServer() as s:
        yield s


def vlm(server, **kw):
    return VLMSelector(VLMConfig.from_env(base_url=server.url, api_key="test-key", model="fake-vlm", timeout=5, **kw))


def _img(lying: bool) -> np.ndarray:
    a = np.zeros((16, 16, 3), np.uint8)
    a[..., 0 if lying else 1] = 200
    return a


def test_vlm_five_tasks_with_images(server):
    sel = vlm(server)
    want = {"T1": "bleach_upper_middle", "T2": "bleach_bottom", "T3": "bleach_upper_middle",
            "T4": "bleach_lying", "T5": "bleach_lying"}
    for key, spec in TASKS.items():
        out = sel.select(_img(spec.scene == "lying"), spec.instruction, LIB.skills)
        assert out.name == want[key] and out.rationale and out.backend == "vlm"
    req = server.requests[0]
    assert req["auth"] == "Bearer test-key" and req["body"]["model"] == "fake-vlm"
    parts = req["body"]["messages"][1]["content"]
    assert parts[1]["image_url"]["url"].startswith("data:image/png;base64,")
    text = parts[0]["text"]
    for i, s in enumerate(LIB.skills):
        assert f"{i + 1}. {s.description}" in text
    assert "JSON" in req["body"]["messages"][0]["content"]


def test_vlm_without_image_gets_state_text(server):
    out = vlm(server).select(None, "grasp the bottom", LIB.skills, scene="lying")
    assert out.name == "bleach_lying"
    assert "is lying" in server.requests[-1]["body"]["messages"][1]["content"][0]["text"]


def test_malformed_then_retry(server):
    server.script = ["I am not sure what you mean.", 500, "Skill 1, because the bottom was asked for."]
    out = vlm(server, max_retries=2).select(_img(False), "x", LIB.skills)
    assert out.name == "bleach_bottom" and out.details["attempts"] == 3
    assert len(server.requests) == 3


def test_always_malformed_is_one_line_error(server):
    server.script = ["no idea"] * 3
    with pytest.raises(SelectorError, match="after 3 attempts") as e:
        vlm(server, max_retries=2).select(None, "x", LIB.skills, scene="standing")
    assert "\n" not in str(e.value)


def test_no_key_and_no_server(monkeypatch):
    for k in ("OPENAI_API_KEY", "ADADEX_VLM_API_KEY", "ADADEX_VLM_BASE_URL", "OPENAI_BASE_URL", "ADADEX_VLM_MODEL"):
        monkeypatch.delenv(k, raising=False)
    with pytest.raises(SelectorError, match="no API key"):
        make_selector("vlm").select(None, "x", LIB.skills, scene="standing")
    monkeypatch.setenv("OPENAI_API_KEY", "k")
    with pytest.raises(SelectorError, match="no server"):
        make_selector("vlm").select(None, "x", LIB.skills, scene="standing")


def test_env_config_and_unreachable_server(monkeypatch):
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]  # closed once the block ends: nothing listens there
    monkeypatch.setenv("ADADEX_VLM_BASE_URL", f"http://127.0.0.1:{port}/v1")
    monkeypatch.setenv("ADADEX_VLM_MODEL", "m1")
    monkeypatch.setenv("OPENAI_API_KEY", "k")
    sel = make_selector("vlm", timeout=2, max_retries=1)
    assert sel.config.model == "m1" and sel.config.base_url.endswith(f"{port}/v1")
    with pytest.raises(SelectorError, match="cannot reach") as e:
        sel.select(None, "x", LIB.skills, scene="standing")
    assert "\n" not in str(e.value)


@pytest.mark.parametrize("text, idx", [
    ('{"skill": 2, "rationale": "Upper grasp."}', 1),
    ('```json\n{"skill": "3", "rationale": "Lying."}\n```', 2),
    ('Sure! {"skill_number": 1, "reason": "a. b. c. d."}', 0),
    ("Skill 2", 1),
    ("I choose skill #3 since it is lying.", 2),
    ("2", 1),
    (" 1. The base grasp fits.", 0),
])
def test_parse_reply(text, idx):
    i, why = parse_reply(text, 3)
    assert i == idx
    assert why.count(".") <= 3


@pytest.mark.parametrize("text", ["", "no idea", '{"skill": 7}', "Skill 9", '{"rationale": "x"}'])
def test_parse_reply_malformed(text):
    with pytest.raises(ValueError):
        parse_reply(text, 3)


def test_random_is_seeded_and_ignores_inputs():
    a = [RandomSelector(seed=3).select(None, "grasp the top", LIB.skills).name for _ in range(1)]
    s1, s2 = RandomSelector(seed=3), RandomSelector(seed=3)
    seq1 = [s1.select(None, "grasp the top", LIB.skills, scene="lying").name for _ in range(60)]
    seq2 = [s2.select(_img(True), "whatever", LIB.skills).name for _ in range(60)]
    assert seq1 == seq2 and seq1[0] == a[0]
    assert set(seq1) == set(LIB.names)
    seq3 = [RandomSelector(seed=4).select(None, "", LIB.skills).name for _ in range(1)]
    assert isinstance(seq3[0], str)


# ---------------------------------------------------------------- issue 19 / 15: names, guard, bad bodies


@pytest.mark.parametrize("text, idx", [
    ('{"skill": "bleach_bottom", "rationale": "Low grasp."}', 0),
    ('{"skill": "Bleach upper middle"}', 1),
    ('{"skill_name": "bleach_lying", "reason": "It lies."}', 2),
    ('```json\n{"skill": "bleach-lying"}\n```', 2),
    ('{"skill": "S2"}', 1),
    ('{"skill": "skill 3"}', 2),
    ("I pick bleach_upper_middle because the top was asked for.", 1),
])
def test_parse_reply_names(text, idx):
    assert parse_reply(text, 3, LIB.names)[0] == idx


@pytest.mark.parametrize("text", ['{"skill": "bleach_middle"}', "either bleach_bottom or bleach_lying",
                                  '{"skill": "the bleach_bottom one or bleach_lying"}'])
def test_parse_reply_bad_names(text):
    with pytest.raises(ValueError):
        parse_reply(text, 3, LIB.names)


def test_vlm_reply_naming_the_skill(server):
    server.script = ['{"skill": "bleach_bottom", "rationale": "The person wants the base."}']
    out = vlm(server).select(_img(False), "hold it near the base", LIB.skills, scene="standing")
    assert out.name == "bleach_bottom" and out.index == 0 and "guard" not in out.details


@pytest.mark.parametrize("reply, scene, want", [
    ('{"skill": "bleach_lying", "rationale": "Lying skill."}', "standing", "bleach_upper_middle"),
    ('{"skill": 3}', {"obj_pose": [0, 0, 0.12, 1, 0, 0, 0]}, "bleach_upper_middle"),
    ('{"skill": 1, "rationale": "Bottom."}', "lying", "bleach_lying"),
])
def test_guard_overrides_an_infeasible_vlm_choice(server, reply, scene, want):
    server.script = [reply]
    out = vlm(server).select(None, "grab it by the top", LIB.skills, scene=scene)
    assert out.name == want and out.backend == "vlm"
    assert out.details["guard"]["overridden"] != want and "preconditions guard" in out.rationale
    assert out.details["guard"]["reason"].startswith("needs a")


def test_guard_can_be_switched_off_and_needs_a_scene(server):
    server.script = ['{"skill": 3}', '{"skill": 3}']
    sel = VLMSelector(VLMConfig.from_env(base_url=server.url, api_key="k", model="m", timeout=5), guard=False)
    assert sel.select(None, "x", LIB.skills, scene="standing").name == "bleach_lying"
    # image only, no state: nothing for the guard to check
    assert vlm(server).select(_img(False), "x", LIB.skills).name == "bleach_lying"


def test_random_with_guard():
    sel = make_selector("random", seed=0, guard=True)
    picks = {sel.select(None, "x", LIB.skills, scene="standing").name for _ in range(40)}
    assert picks == {"bleach_bottom", "bleach_upper_middle"}
    assert {sel.select(None, "x", LIB.skills, scene="lying").name for _ in range(10)} == {"bleach_lying"}
    assert len({make_selector("random", seed=0).select(None, "x", LIB.skills, scene="standing").name
                for _ in range(1)}) == 1


@pytest.mark.parametrize("body, match", [
    ((200, "text/html", b"<html><body>502 Bad Gateway</body></html>"), "HTML page"),
    ((200, "application/json", b"not json at all"), "not JSON"),
    ((200, "application/json", b'{"foo": 1}'), "not a chat completion"),
    ((200, "application/json", b"[1, 2]"), "not a chat completion"),
    ((200, "text/plain", b""), "empty body"),
    ((502, "text/html", b"<html>oops</html>"), "HTTP 502"),
])
def test_bad_server_bodies_one_line(server, body, match):
    server.script = [body, body]
    with pytest.raises(SelectorError, match=match) as e:
        vlm(server, max_retries=1).select(None, "x", LIB.skills, scene="standing")
    assert "\n" not in str(e.value) and "after 2 attempts" in str(e.value)


def test_bad_body_then_good_reply(server):
    server.script = [(200, "text/html", b"<html>login</html>"), '{"skill": 2}']
    out = vlm(server, max_retries=1).select(None, "x", LIB.skills, scene="standing")
    assert out.name == "bleach_upper_middle" and out.details["attempts"] == 2


@pytest.mark.parametrize("kw, match", [({"timeout": -1}, "timeout"), ({"timeout": 0}, "timeout"),
                                       ({"max_retries": -5}, "retries"), ({"max_retries": 1.5}, "retries")])
def test_bad_vlm_settings(kw, match):
    with pytest.raises(SelectorError, match=match):
        VLMConfig.from_env(base_url="http://127.0.0.1:1/v1", api_key="k", **kw)


def test_vlm_refuses_an_over_long_instruction(server):
    with pytest.raises(SelectorError, match="at most"):
        vlm(server).select(None, "x" * 114_000, LIB.skills, scene="standing")
    assert server.requests == []  # nothing was sent


def test_a_trickling_reply_is_cut_at_the_timeout(server):
    """A server that sends one byte every 0.3 s passes every per-read timeout; the whole reply is bounded."""
    import time

    body = json.dumps({"choices": [{"message": {"content": '{"skill": 1}'}}]}).encode()
    server.script = [{"trickle": body, "delay": 0.3}]
    t0 = time.monotonic()
    with pytest.raises(SelectorError, match=r"no whole reply within 2 s") as e:
        VLMSelector(VLMConfig.from_env(base_url=server.url, api_key="k", model="m", timeout=2, max_retries=0)).select(
            None, "x", LIB.skills, scene="standing")
    assert time.monotonic() - t0 < 10 and "\n" not in str(e.value)


def test_a_huge_reply_is_refused(server):
    big = json.dumps({"choices": [{"message": {"content": "x" * 3_000_000}}]}).encode()
    server.script = [(200, "application/json", big)]
    with pytest.raises(SelectorError, match="larger than 1000000 bytes"):
        VLMSelector(VLMConfig.from_env(base_url=server.url, api_key="k", model="m", timeout=10, max_retries=0)).select(
            None, "x", LIB.skills, scene="standing")
