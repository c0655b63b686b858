"""References refined in simulation (version 3, adadex.algos.refine): built from recordings, fresh
against their kinematic base, reproduced by an open-loop replay, refused when stale."""

from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pytest

from adadex.algos.refine import Recording, RefineSettings, refine, refined_reference
from adadex.retarget.build import REFINED_DIR, load_kinematic_reference
from adadex.retarget.reference import ReferenceError, RobotReference

SHIPPED = sorted(p.stem for p in REFINED_DIR.glob("*.npz"))


def _fake_recording(ref: RobotReference, steps: int, cf: int) -> Recording:
    """States at i / cf taken from the kinematic reference's own frames (so interpolation is checkable)."""
    idx = np.minimum(np.round(np.arange(steps + 1) * ref.fps / cf).astype(int), ref.num_frames - 1)
    return Recording(qpos=ref.qpos[idx], tips=ref.fingertip_rel_obj[idx], hand=ref.hand_base_pose[idx],
                     obj=ref.object_pose[idx], success=True, max_lift=0.2, gate_steps=5, steps=steps)


def test_refined_reference_keeps_commands_and_takes_recorded_states():
    ref = load_kinematic_reference("sugar_pose2")
    cf, lead, steps = 20, 2, 30
    rec = _fake_recording(ref, steps, cf)
    out = refined_reference(ref, rec, cf, lead, {"schedule": "realtime", "refined": {}})
    n_expected = int(np.floor((steps + lead) / cf * ref.fps + 1e-9)) + 1
    assert out.num_frames == n_expected
    np.testing.assert_array_equal(out.qpos, ref.qpos[:n_expected])  # the commands run `lead` steps past the recording
    k = 4 * int(ref.fps / cf)  # a frame time that coincides with recorded state 4 (fps is a multiple of cf)
    np.testing.assert_allclose(out.fingertip_rel_obj[k], rec.tips[4], atol=1e-9)
    np.testing.assert_allclose(out.object_pose[k], rec.obj[4], atol=1e-9)
    last = int(round(steps / cf * ref.fps))
    np.testing.assert_allclose(out.fingertip_rel_obj[last:], np.broadcast_to(rec.tips[-1], out.fingertip_rel_obj[last:].shape), atol=1e-9)
    assert out.pregrasp_index <= out.num_frames - 1


def test_refined_references_ship_for_most_envs():
    """Refined grasps ship for all 8 object-pose envs (issue 14 asks for 6; sugar_pose2's needed the grasp yaw,
    results/refine): losing one is a regression."""
    from adadex.envs import ENV_TASKS

    assert set(ENV_TASKS) <= set(SHIPPED), SHIPPED


def test_noisy_replay_of_a_refined_reference_still_lifts():
    """The refined grasp is not a knife edge: Gaussian noise of 0.1 action bounds on every command of an
    open-loop replay still lifts mustard_pose1 to success."""
    from adadex.envs import make_env
    from adadex.envs.replay import replay_trace

    ref = RobotReference.load(REFINED_DIR / "mustard_pose1.npz")
    env = make_env("mustard_pose1", reference=ref)
    try:
        env.reset(seed=1000)
        tr = replay_trace(env, ref, 80, action_noise=0.1, rng=np.random.default_rng(1000))
    finally:
        env.close()
    assert tr.success.any() and np.abs(tr.commanded_delta).max() > 0


@pytest.mark.parametrize("task", SHIPPED)
def test_shipped_refined_reference_is_fresh_and_provenanced(task):
    ref = RobotReference.load(REFINED_DIR / f"{task}.npz")
    r = ref.provenance["refined"]
    assert r["base_reference_hash"] == load_kinematic_reference(task).content_hash(), "stale: run python -m adadex.algos.refine"
    assert r["simulated_steps"] > 0 and r["recorded_steps"] > 0 and 1 <= len(r["curve"]) <= r["settings"]["generations"]
    assert not str(r["git_commit"]).endswith("-dirty"), "refined from a dirty tree"
    assert ref.provenance.get("schedule") == "realtime"
    json.dumps(ref.provenance)  # serialisable


@pytest.mark.parametrize("task", SHIPPED)
def test_refined_reference_replay_reproduces_its_recording(task):
    """At the fixed pose an open-loop replay of the refined reference is the recorded rollout again: the same
    success, and fingertips on the reference's scheduled frames (<= 1 mm summed) until the first contact.
    (After contact a rollout is chaotic: on this machine it matches to the bit, but PhysX on another CPU can
    differ in the last bits; the refined grasps lift from perturbed poses too, so success must still hold.)"""
    from adadex.envs import make_env
    from adadex.envs.replay import replay_trace

    ref = RobotReference.load(REFINED_DIR / f"{task}.npz")
    r = ref.provenance["refined"]
    env = make_env(task, reference=ref)
    try:
        env.unwrapped.set_pose_noise(0.0)
        env.reset(seed=1000)
        tr = replay_trace(env, ref, 80, lead=r["lead_steps"])
    finally:
        env.close()
    assert bool(tr.success.any()) == r["success"]
    err = np.linalg.norm(tr.tips[:, :, :3] - ref.fingertip_rel_obj[tr.frames, :, :3], axis=-1).sum(-1)
    touch = np.nonzero(tr.contacts.any(axis=1))[0]
    first = int(touch[0]) if touch.size else len(err)
    assert first > 10 and err[:first].max() <= 1e-3, (first, err[:first].max())


def test_stale_refined_reference_is_refused(tmp_path, monkeypatch):
    import adadex.retarget.build as build
    from adadex.retarget import load_reference

    base = load_kinematic_reference("sugar_pose2")
    stale = replace(base, provenance=dict(base.provenance, refined={"base_reference_hash": "0" * 16}))
    monkeypatch.setattr(build, "REFINED_DIR", tmp_path)
    stale.save(tmp_path / "sugar_pose2.npz")
    with pytest.raises(ReferenceError, match="refresh it with `python -m adadex.algos.refine sugar_pose2`"):
        load_reference("sugar_pose2")
    assert load_reference("sugar_pose2", build.RetargetSettings()).content_hash() == base.content_hash()
    fresh = replace(base, provenance=dict(base.provenance, refined={"base_reference_hash": base.content_hash()}))
    fresh.save(tmp_path / "sugar_pose2.npz")
    assert load_reference("sugar_pose2").provenance["refined"]["base_reference_hash"] == base.content_hash()


def test_refine_counts_every_simulated_step():
    s = RefineSettings(generations=1, population=2, robust_episodes=0)
    ref = refine("sugar_pose2", s)
    r = ref.provenance["refined"]
    assert r["curve"][-1]["steps"] == r["search_steps"] and r["search_steps"] + r["recorded_steps"] == r["simulated_steps"]
    assert 2 <= r["curve"][0]["steps"] <= 2 * s.horizon
    lo, hi = np.array(s.lower), np.array(s.upper)
    x = np.array([r["edit"][k] for k in ("approach", "lateral", "height", "squeeze", "extra_lift")])
    assert np.all(x >= lo - 1e-9) and np.all(x <= hi + 1e-9)


def test_rebuild_from_the_report_is_the_same_reference():
    """The report keeps the exact edit (a grasp can hinge on its 7th digit): rebuilding from it gives the
    same reference, bit for bit."""
    s = RefineSettings(generations=1, population=2, robust_episodes=0)
    first = refine("sugar_pose2", s)
    r = first.provenance["refined"]
    again = refine("sugar_pose2", s, edit=json.loads(json.dumps(r["edit"])), search_record=json.loads(json.dumps(r)))
    assert again.content_hash() == first.content_hash()
    assert again.provenance["refined"]["simulated_steps"] == r["simulated_steps"]


def test_only_robust_grasps_ship():
    from adadex.algos.refine import is_grasp

    ref = load_kinematic_reference("sugar_pose2")

    def with_(**kw):
        r = {"success": True, "max_lift_m": 0.2, "contact_gate_steps": 12, "robust_wins": 1, "max_consecutive_dist": 0.015,
             "settings": {"robust_episodes": 2}}
        r.update(kw)
        return replace(ref, provenance=dict(ref.provenance, refined=r))

    assert is_grasp(with_(), 0.04) == (True, "grasp")
    assert not is_grasp(with_(success=False, max_lift_m=0.05), 0.04)[0]
    assert "knife-edge" in is_grasp(with_(robust_wins=0), 0.04)[1]
    assert "apart" in is_grasp(with_(max_consecutive_dist=0.03), 0.04)[1]


def test_refine_cli_takes_a_search_box_and_refuses_an_empty_one(capsys):
    from adadex.algos.refine import main

    assert main(["sugar_pose1", "--lower", "0", "0", "0", "0", "0", "--upper", "0", "1", "1", "1", "1"]) == 2
    err = capsys.readouterr().err
    assert "search box is empty" in err and "approach" in err


def test_a_six_value_box_also_searches_the_grasp_yaw(capsys):
    """With a sixth bound the search varies grasp_yaw too (recorded in the edit, inside its bounds); the report
    table names it; a box of another length is one clear error."""
    from adadex.algos.refine import main
    from adadex.envs import make_env

    s = RefineSettings(generations=1, population=2, robust_episodes=0, lower=RefineSettings.lower + (-0.5,),
                       upper=RefineSettings.upper + (0.5,))
    assert s.params[-1] == "grasp_yaw" and s.start_mean()[-1] == 0.0
    r = refine("sugar_pose2", s).provenance["refined"]
    assert set(r["edit"]) == set(s.params) and -0.5 <= r["edit"]["grasp_yaw"] <= 0.5
    # a turned grasp also turns the path's first frame: the recording starts the robot there, so an env on the
    # refined reference (which starts the robot at its frame 0) begins where the recorded targets begin
    s = RefineSettings(generations=1, population=1, elites=1, robust_episodes=0, lower=s.lower, upper=s.upper,
                       init_mean=RefineSettings.init_mean + (0.4,))
    ref = refine("sugar_pose2", s)
    assert ref.provenance["refined"]["edit"]["grasp_yaw"] == pytest.approx(0.4)
    env = make_env("sugar_pose2", reference=ref)
    try:
        env.unwrapped.set_pose_noise(0.0)
        env.reset(seed=1000)
        tips0 = env.unwrapped._relative()["rel_obj"][0, :5, :3].cpu().numpy()
    finally:
        env.close()
    assert np.linalg.norm(tips0 - ref.fingertip_rel_obj[0, :, :3], axis=-1).sum() <= 1e-3
    assert main(["sugar_pose1", "--lower", "0", "0", "0", "0", "--upper", "1", "1", "1", "1"]) == 2
    assert "5 values" in capsys.readouterr().err


def test_report_table_shows_a_searched_grasp_yaw(tmp_path):
    from adadex.algos.refine import report_table

    r = {"success": False, "contact_gate_steps": 3, "edit": {"approach": 0.0, "lateral": 0.0, "height": 0.0, "squeeze": 0.4,
         "extra_lift": 0.02, "grasp_yaw": 0.5236}, "settings": {"population": 2, "robust_episodes": 0}, "curve": [{}],
         "simulated_steps": 10, "search_git_commit": "abcdef0"}
    (tmp_path / "t.json").write_text(json.dumps({"task": "t", "reason": "no lift", "refined": r}))
    assert "grasp yaw 30 deg" in report_table(tmp_path)


def test_a_moved_robust_replay_follows_the_object_from_a_moved_start():
    """robust_move: the perturbed replay's reference is moved with the drawn object pose and the robot starts at
    the moved first frame (the hand in the same place relative to the object as the unmoved replay's); the env
    counts a pose inside the unmoved start instead of drawing it again."""
    from adadex.algos.refine import record
    from adadex.envs import make_env

    s = RefineSettings(robust_move=True)
    base = load_kinematic_reference("sugar_pose2")
    env = make_env("sugar_pose2", reference=base, horizon=3, start_check="count")
    try:
        still = record(env, base, replace(s, horizon=3), sigma=0.0, seed=5)
        moved = record(env, base, replace(s, horizon=3), sigma=1.0, seed=5, move=True)
        assert env.unwrapped.start_check == "count" and env.unwrapped.start_redraws_total == 0
    finally:
        env.close()
    assert np.abs(moved.obj[0, :2] - still.obj[0, :2]).max() > 1e-3  # another initial pose ...
    # ... and the fingertips start where they do at the reference's own pose, in the object's frame
    assert np.linalg.norm(moved.tips[0, :, :3] - still.tips[0, :, :3], axis=-1).max() <= 2e-3
    assert np.abs(moved.qpos[0] - still.qpos[0]).max() > 1e-3  # the arm moved to reach it


def test_a_robust_replay_can_move_to_a_pose_estimate_and_count_the_hold():
    """robust_estimate_noise moves the reference to the true pose plus an error drawn from the replay's seed (the
    same seed, the same estimate); robust_hold_s wins only when the object is still up after the horizon and the
    hold, whose steps count."""
    from adadex.algos.refine import moved_to_object, robust_replay
    from adadex.envs import make_env

    base = load_kinematic_reference("sugar_pose2")
    env = make_env("sugar_pose2", reference=base, horizon=3, start_check="count")
    try:
        u = env.unwrapped
        u.set_pose_noise(1.0)
        env.reset(seed=3)
        exact = moved_to_object(u, base)
        est = [moved_to_object(u, base, (5.0, 3.0), seed=k) for k in (11, 11, 12)]
        s = RefineSettings(robust_move=True, robust_sigma=1.0, robust_hold_s=0.1, horizon=3)
        won, steps = robust_replay(env, base, s, seed=3)
    finally:
        env.close()
    assert np.abs(est[0].qpos - exact.qpos).max() > 1e-4 and np.array_equal(est[0].qpos, est[1].qpos)
    assert not np.array_equal(est[0].qpos, est[2].qpos)
    assert won is False and steps == 3 + 2  # the kinematic reference lifts nothing in 3 steps; 0.1 s = 2 steps held


def test_fresh_replay_poses_change_each_generation_and_never_reach_the_validation_poses():
    from adadex.algos.refine import VALIDATION_SEED_OFFSET, replay_seed

    fixed, fresh = RefineSettings(robust_episodes=4, seed=1), RefineSettings(robust_episodes=4, seed=1, robust_fresh=True)
    assert [replay_seed(fixed, g, 2) for g in range(3)] == [20_002] * 3  # one set of poses for the whole search
    seeds = [replay_seed(fresh, g, e) for g in range(5) for e in range(4)]
    assert len(set(seeds)) == 20 and max(seeds) < 20_000 + VALIDATION_SEED_OFFSET
    with pytest.raises(ValueError, match="validation"):
        replay_seed(fresh, VALIDATION_SEED_OFFSET // 4, 0)


def test_validation_picks_the_top_candidate_that_wins_most_new_poses(monkeypatch):
    """validate_top: the K best lifters by search score are replayed on validation poses (seeds no search replay
    uses); the most validation wins is chosen, ties to the search score; a lucky search score does not decide."""
    import adadex.algos.refine as rf

    seen = []

    def fake_replay(env, cand, s, seed):
        seen.append(seed)
        return (seed - 10_000 - rf.VALIDATION_SEED_OFFSET) < cand, 7  # candidate "k" wins its first k poses

    monkeypatch.setattr(rf, "edited", lambda ref, x, s: int(x[0]))
    monkeypatch.setattr(rf, "robust_replay", fake_replay)
    s = RefineSettings(robust_episodes=2, validate_top=3, validate_episodes=4)
    cands = [rf.Candidate(np.array([k]), score, True, 0.2, 10, 80) for k, score in ((1, 2.0), (3, 1.9), (4, 1.0), (3, 1.8))]
    best, steps = rf.validated(None, None, cands, s)
    assert int(best.x[0]) == 3 and best.score == 1.9 and best.validation_wins == 3  # not the 2.0, not the 1.0 (4th best)
    assert steps == 3 * 4 * 7 and set(seen) == {10_000 + rf.VALIDATION_SEED_OFFSET + e for e in range(4)}
    assert cands[2].validation_wins is None  # outside the top 3


def test_refine_cli_rejects_validation_without_its_episodes(capsys):
    from adadex.algos.refine import main

    assert main(["sugar_pose2", "--validate-top", "3"]) == 2
    assert "--validate-top and --validate-episodes" in capsys.readouterr().err
    assert main(["sugar_pose2", "--robust-episodes", "0", "--robust-fresh"]) == 2


def test_a_validated_search_reports_each_validated_candidate_and_counts_its_steps(monkeypatch):
    import types

    import adadex.algos.refine as rf

    def fake_record(env, cand, s, **kw):
        return Recording(np.zeros((2, 17)), np.zeros((2, 5, 7)), np.zeros((2, 7)), np.zeros((2, 7)), True, 0.21, 12, 50)

    monkeypatch.setattr(rf, "edited", lambda ref, x, s: x)
    monkeypatch.setattr(rf, "record", fake_record)
    monkeypatch.setattr(rf, "robust_replay", lambda env, cand, s, seed: (seed % 2 == 0, 3))
    env = types.SimpleNamespace(unwrapped=types.SimpleNamespace(success_lift=0.2))
    s = RefineSettings(generations=1, population=3, elites=2, robust_episodes=2, robust_fresh=True, validate_top=2,
                       validate_episodes=3)
    best, rows, steps, validated = rf.search(env, None, s)
    assert len(validated) == 2 and all(v["validation_wins"] == 2 for v in validated)  # seeds ...000, ...002 win
    assert best.validation_wins == 2 and set(validated[0]["edit"]) == set(s.params)
    assert steps == 3 * 50 + 3 * 2 * 3 + 2 * 3 * 3  # fixed-pose replays, robust replays, validation replays


def test_a_search_that_ships_nothing_keeps_the_shipped_grasps_report(tmp_path, monkeypatch, capsys):
    import types

    import adadex.algos.refine as rf

    r = {"success": False, "max_lift_m": 0.05, "contact_gate_steps": 0, "max_consecutive_dist": 0.01, "edit": {},
         "simulated_steps": 10}
    monkeypatch.setattr(rf, "refine", lambda *a, **k: types.SimpleNamespace(provenance={"refined": dict(r)}, fps=20.0))
    shipped = {"task": "sugar_pose2", "reason": "grasp", "refined": {"shipped": True}}
    (tmp_path / "sugar_pose2.json").write_text(json.dumps(shipped))
    assert rf.main(["sugar_pose2", "--report", str(tmp_path), "--out", str(tmp_path / "out")]) == 0
    assert json.loads((tmp_path / "sugar_pose2.json").read_text()) == shipped  # untouched
    failed = json.loads((tmp_path / "not_shipped" / "sugar_pose2.json").read_text())
    assert failed["refined"]["shipped"] is False and "not_shipped" in capsys.readouterr().out
    assert rf.main(["sugar_pose1", "--report", str(tmp_path), "--out", str(tmp_path / "out")]) == 0
    assert (tmp_path / "sugar_pose1.json").is_file()  # no shipped report there: the report goes where it always did
