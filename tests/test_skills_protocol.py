import json
import subprocess
import sys

import numpy as np
import pytest
from warm_python import run_python

from adadex.skills import SkillError, SkillLibrary, make_selector
from adadex.skills.protocol import SUCCESS_LIFT, ReplayExecutor, Rollout, make_executor, run_protocol
from adadex.skills.vlm import VLMConfig, VLMSelector

LIB = SkillLibrary.load()


def _check(res, trials):
    assert set(res["tasks"]) == {"T1", "T2", "T3", "T4", "T5"}
    for t in res["tasks"].values():
        assert t["trials"] == trials and sum(t["selected"].values()) == trials
        assert 0 <= t["success"] <= t["executed_success"] <= trials
        assert set(t["selected"]) == set(LIB.names)


def test_protocol_offline_fake_env(tmp_path, skills_fakes):
    res = run_protocol(make_selector("offline"), LIB, ReplayExecutor(skills_fakes.fake_reference), trials=3,
                       env_factory=skills_fakes.fake_factory, out_dir=tmp_path, backend="offline")
    _check(res, 3)
    on_disk = json.loads((tmp_path / "offline" / "selection.json").read_text())
    assert on_disk["backend"] == "offline" and on_disk["policies"] == "reference-replay"
    assert on_disk["git_commit"] and on_disk["budget"] == "trials=3"
    sel = {k: v["selected"] for k, v in on_disk["tasks"].items()}
    assert sel["T2"]["bleach_bottom"] == 3 and sel["T3"]["bleach_upper_middle"] == 3
    assert sel["T4"]["bleach_lying"] == 3 and sel["T5"]["bleach_lying"] == 3
    # the fake env lifts whenever the skill fits the orientation: offline picks succeed everywhere
    assert all(v["success"] == 3 for v in on_disk["tasks"].values())
    poses = [p["obj_pose"] for p in on_disk["tasks"]["T1"]["per_trial"]]
    assert len({tuple(p) for p in poses}) == 3  # varied poses
    assert on_disk["images"] == 15  # the fake env renders


def test_protocol_random_is_seeded(tmp_path, skills_fakes):
    a = run_protocol(make_selector("random", seed=1), LIB, ReplayExecutor(skills_fakes.fake_reference), trials=4,
                     env_factory=skills_fakes.fake_factory, backend="random")
    b = run_protocol(make_selector("random", seed=1), LIB, ReplayExecutor(skills_fakes.fake_reference), trials=4,
                     env_factory=skills_fakes.fake_factory, backend="random")
    _check(a, 4)
    assert [t["selected"] for t in a["tasks"].values()] == [t["selected"] for t in b["tasks"].values()]
    picks = {p["skill"] for t in a["tasks"].values() for p in t["per_trial"]}
    assert len(picks) > 1


def test_protocol_vlm_local_server(tmp_path, skills_fakes):
    with skills_fakes.FakeVLMServer() as srv:
        sel = VLMSelector(VLMConfig.from_env(base_url=srv.url, api_key="k", model="fake", timeout=5))
        res = run_protocol(sel, LIB, ReplayExecutor(skills_fakes.fake_reference), trials=2, env_factory=skills_fakes.fake_factory,
                           out_dir=tmp_path, backend="vlm")
        assert len(srv.requests) == 10
    _check(res, 2)
    assert res["tasks"]["T4"]["selected"]["bleach_lying"] == 2  # decided from the image colour
    assert res["tasks"]["T2"]["selected"]["bleach_bottom"] == 2
    assert (tmp_path / "vlm" / "selection.json").exists()


def test_policy_executor_missing_checkpoint_one_line(tmp_path, skills_fakes):
    with pytest.raises(SkillError, match="checkpoint not found"):
        run_protocol(make_selector("offline"), LIB, make_executor("policy", root=str(tmp_path)), trials=1,
                     env_factory=skills_fakes.fake_factory, tasks=["T1"])


def test_cli_select():
    out = run_python([sys.executable, "-m", "adadex.skills", "select", "--instruction", "hold it near the base",
                      "--scene", "standing"], timeout=60)
    assert out.returncode == 0, out.stderr
    d = json.loads(out.stdout)
    assert d["skill"] == "bleach_bottom" and d["rationale"]
    bad = subprocess.run([sys.executable, "-m", "adadex.skills", "select", "--instruction", "x", "--backend", "vlm",
                          "--scene", "lying"], capture_output=True, text=True, timeout=60,
                         env={"PATH": "/usr/bin:/bin"})
    assert bad.returncode == 2 and bad.stderr.strip().count("\n") == 0 and "API key" in bad.stderr


# ---------------------------------------------------------------- the real env (skips only without a render device)


def _real_env_or_skip(task="bleach_bottom"):
    """The real env; a failure to build it skips only when SAPIEN finds no render device (any other error fails)."""
    from adadex.envs.tasks import vulkan_device_reason
    from adadex.skills.protocol import default_env_factory

    try:
        return default_env_factory(task, seed=0)
    except Exception:
        reason = vulkan_device_reason()
        if reason is not None:
            pytest.skip(f"real env not available: {reason}")
        raise


@pytest.mark.slow
def test_protocol_real_env_three_backends(tmp_path, skills_fakes):
    _real_env_or_skip("bleach_bottom").close()
    cache: dict = {}
    plan = {"offline": ["T2", "T3", "T5"], "random": ["T1"], "vlm": ["T4"]}
    try:
        with skills_fakes.FakeVLMServer() as srv:
            sels = {"offline": make_selector("offline"), "random": make_selector("random", seed=0),
                    "vlm": VLMSelector(VLMConfig.from_env(base_url=srv.url, api_key="k", model="fake", timeout=5))}
            for name, sel in sels.items():
                res = run_protocol(sel, LIB, make_executor("replay"), trials=1, out_dir=tmp_path, backend=name,
                                   tasks=plan[name], env_cache=cache)
                for t in res["tasks"].values():
                    assert sum(t["selected"].values()) == 1
                    assert np.isfinite(t["per_trial"][0]["lift_m"])
                assert (tmp_path / name / "selection.json").exists()
    finally:
        for e in cache.values():
            e.close()
    off = json.loads((tmp_path / "offline" / "selection.json").read_text())
    assert off["policies"] == "reference-replay"
    assert off["tasks"]["T5"]["selected"]["bleach_lying"] == 1  # orientation read from the real object pose
    assert off["tasks"]["T2"]["selected"]["bleach_bottom"] == 1
    assert off["tasks"]["T3"]["selected"]["bleach_upper_middle"] == 1


def test_real_env_skip_only_without_render_device(monkeypatch):
    import adadex.envs.tasks as tasks
    import adadex.skills.protocol as protocol

    def broken(*a, **k):
        raise RuntimeError("env broke")

    monkeypatch.setattr(protocol, "default_env_factory", broken)
    monkeypatch.setattr(tasks, "vulkan_device_reason", lambda: None)
    with pytest.raises(RuntimeError, match="env broke"):  # a real failure is not hidden as a skip
        _real_env_or_skip()
    monkeypatch.setattr(tasks, "vulkan_device_reason", lambda: "no Vulkan render device: RuntimeError: none")
    with pytest.raises(pytest.skip.Exception, match="no Vulkan render device"):
        _real_env_or_skip()


def test_edit_policy_executor_replays_the_rule_and_refuses_a_wrong_one(tmp_path):
    """A trained edit rule (here a zero one: the identity edit) is found beside the skill's metrics.json and
    executed on the real env; a missing rule or one trained on another reference is one line."""
    from adadex.retarget import load_reference
    from adadex.retarget.edit import EDIT_RULE_NAME, EditRule

    with pytest.raises(SkillError, match="no edit rule"):
        run_protocol(make_selector("offline"), LIB, make_executor("edit_policy", results_root=str(tmp_path)), trials=1,
                     tasks=["T2"], use_images=False)
    skill = LIB.get("bleach_bottom")
    folder = skill.metrics_path(tmp_path).parent
    folder.mkdir(parents=True)
    zero = (np.zeros((4, 3)), np.zeros(4), np.zeros((5, 4)), np.zeros(5))
    rule = EditRule(zero, np.zeros(5), np.full(5, 0.01), 0.05, 0.5, 8, "not-this-reference")
    rule.save(folder / EDIT_RULE_NAME)
    with pytest.raises(SkillError, match="was trained on reference not-this-reference"):
        run_protocol(make_selector("offline"), LIB, make_executor("edit_policy", results_root=str(tmp_path)), trials=1,
                     tasks=["T2"], use_images=False)
    EditRule(zero, np.zeros(5), np.full(5, 0.01), 0.05, 0.5, 8, load_reference(skill.reference).content_hash()).save(
        folder / EDIT_RULE_NAME)
    res = run_protocol(make_selector("offline"), LIB, make_executor("edit_policy", results_root=str(tmp_path)), trials=1,
                       tasks=["T2"], use_images=False)
    trial = res["tasks"]["T2"]["per_trial"][0]
    assert res["executor"] == "edit_policy" and trial["skill"] == "bleach_bottom" and isinstance(trial["lifted"], bool)
    assert res["checkpoints"]["bleach_bottom"]["edit_rule"].endswith(EDIT_RULE_NAME)


def test_rollout_max_lift_sees_a_lift_that_was_dropped():
    z = np.array([0.03, 0.10, 0.03 + SUCCESS_LIFT + 0.01, 0.03])  # lifted past the success height, then dropped
    pose = np.zeros((4, 7))
    pose[:, 2], pose[:, 3] = z, 1.0
    ro = Rollout(np.zeros((4, 17)), np.zeros((3, 17)), pose, success=False)
    assert ro.lift == 0.0 and abs(ro.max_lift - (SUCCESS_LIFT + 0.01)) < 1e-12
