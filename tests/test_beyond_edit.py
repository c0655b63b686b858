"""Beyond the paper: reference edits, the object-centric transform, residual actions, the edit search."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch

from adadex.retarget.build import load_kinematic_reference
from adadex.retarget.edit import (
    ReferenceEdit,
    approach_frame,
    edit_reference,
    edited_reference,
    load_edit,
    object_shift,
    transform_reference,
    yaw_about,
)
from adadex.retarget.kinematics import pose_to_se3, se3_to_pose
from adadex.robot import FINGER_Q1_CAP

TASK = "mustard_pose1"


@pytest.fixture(scope="module")
def ref():
    return load_kinematic_reference(TASK)  # the edit's geometry on the retargeted (FK-consistent) reference


def test_identity_edit_is_the_reference(ref):
    assert edit_reference(ref, ReferenceEdit()) is ref


def test_offset_moves_the_hand_base_from_the_pregrasp_on(ref):
    e = ReferenceEdit(approach=0.02, lateral=-0.01, height=0.015, ramp=6)
    out = edit_reference(ref, e)
    want = approach_frame(ref) @ np.array([0.02, -0.01, 0.015])
    pre = ref.pregrasp_index
    d = out.hand_base_pose[:, :3] - ref.hand_base_pose[:, :3]
    assert np.allclose(d[pre:], want, atol=2e-4)  # the whole offset from the pre-grasp on (IK within 0.2 mm)
    assert np.allclose(d[: pre - 6], 0.0, atol=2e-4)  # untouched before the ramp
    assert out.ik_err_pos.max() < 2e-4 and out.ik_err_rot.max() < 2e-3
    # fingertips in the object frame follow the hand (FK recomputed, not copied)
    assert not np.allclose(out.fingertip_rel_obj[pre:], ref.fingertip_rel_obj[pre:], atol=1e-3)
    assert np.allclose(out.qpos[:, 7:], ref.qpos[:, 7:])  # hand joints untouched without a squeeze


def test_squeeze_and_extra_lift(ref):
    out = edit_reference(ref, ReferenceEdit(squeeze=0.5, extra_lift=0.05))
    pre = ref.pregrasp_index
    flex = [2, 4, 6, 8]  # index..pinky q1 in HAND_JOINTS
    assert np.allclose(out.qpos[:pre, 7:], ref.qpos[:pre, 7:])
    assert np.all(out.qpos[-1, 7:][flex] >= ref.qpos[-1, 7:][flex] + 0.5 - 1e-9) or np.any(
        np.isclose(out.qpos[-1, 7:][flex], FINGER_Q1_CAP))
    assert np.all(out.qpos[:, 7:][:, flex] <= FINGER_Q1_CAP + 1e-9)
    assert out.hand_base_pose[-1, 2] - ref.hand_base_pose[-1, 2] == pytest.approx(0.05, abs=3e-4)
    assert np.allclose(out.hand_base_pose[: pre + 1, :3], ref.hand_base_pose[: pre + 1, :3], atol=2e-4)


def test_transform_is_object_centric(ref):
    dxy, yaw = np.array([0.04, -0.03]), 0.4
    out = transform_reference(ref, dxy, yaw)
    assert np.allclose(out.fingertip_rel_obj[..., :3], ref.fingertip_rel_obj[..., :3], atol=3e-4)
    D = yaw_about(ref.object_pose[0, :3], dxy, yaw)
    for t in (0, ref.pregrasp_index, ref.num_frames - 1):
        want = se3_to_pose(D * pose_to_se3(ref.hand_base_pose[t]))
        assert np.allclose(out.hand_base_pose[t, :3], want[:3], atol=2e-4)
    got_dxy, got_yaw = object_shift(ref, out.object_pose[0])
    assert np.allclose(got_dxy, dxy, atol=1e-9) and got_yaw == pytest.approx(yaw, abs=1e-9)


def test_load_edit(tmp_path):
    e, info = load_edit({"approach": 0.01, "squeeze": 0.2})
    assert e.approach == 0.01 and info["steps"] == 0
    p = tmp_path / "metrics.json"
    p.write_text(json.dumps({"edit": {"height": -0.02, "ramp": 5}, "total_steps": 1234, "first_success_step": 99}))
    e, info = load_edit(str(p))
    assert e.height == -0.02 and e.ramp == 5 and info == {"steps": 1234, "first_success_step": 99}
    with pytest.raises(FileNotFoundError, match="run the edit search first"):
        load_edit(str(tmp_path / "missing.json"))
    p.write_text("{}")
    with pytest.raises(ValueError, match="no readable 'edit' entry"):
        load_edit(str(p))
    with pytest.raises(ValueError, match="unexpected keyword"):
        load_edit({"bogus": 1.0})


def _run_zero(env, steps=80):
    lifts = []
    for _ in range(steps):
        _, _, term, _, info = env.step(np.zeros(13, np.float32))
        lifts.append(float(info["obj_lift"][0]))
        if bool(term[0]):
            break
    return env.unwrapped.agent.robot.get_qpos()[0].numpy().copy(), lifts


def test_residual_zero_action_replays_the_reference(ref):
    """residual mode, zero action == the open-loop replay of the same reference (bit for bit)."""
    from adadex.envs import make_env
    from adadex.envs.replay import replay_reference

    edit = {"approach": 0.01, "squeeze": 0.3}
    edited = edit_reference(ref, ReferenceEdit(**edit))
    a = make_env(TASK, reference=edited, horizon=40)
    a.reset(seed=3)
    replay_reference(a, edited, 40, lead=0)  # the residual base is the schedule itself, without the PD lead
    qa = a.unwrapped.agent.robot.get_qpos()[0].numpy().copy()
    b = make_env(TASK, horizon=40, reference=edited_reference(ref, ReferenceEdit(**edit), {"total_steps": 0}),
                 action_mode="residual")
    b.reset(seed=3)
    qb, _ = _run_zero(b, 40)
    assert np.array_equal(qa, qb)
    with pytest.raises(ValueError, match="action_mode"):
        make_env(TASK, horizon=10, action_mode="absolute")
    a.close()
    b.close()


def test_the_object_centric_move_can_be_planned_from_a_pose_estimate():
    """pose_estimate_noise (mm, deg): the reference moves to the true pose plus an error drawn from the episode's seed
    alone (the same seed, the same plan; another seed, another); the object itself stays where it was drawn. Without
    the object-centric move there is nothing to plan: one clear error."""
    from adadex.envs import make_env
    from adadex.envs.grasp_env import ESTIMATE_STREAM
    from adadex.envs.registry import reference_schedule
    from adadex.geometry import pose_estimate_error

    targets, poses = {}, {}
    for noise in (None, (5.0, 3.0)):
        env = make_env(TASK, horizon=20, action_mode="residual", object_centric=True, pose_estimate_noise=noise)
        u = env.unwrapped
        u.set_pose_noise(1.0)
        for seed in (5, 6, 5):
            env.reset(seed=seed)
            targets.setdefault(noise, []).append(u.reference_targets(0).clone())
            poses.setdefault(noise, []).append(u.obj_init_pose[0].clone())
        env.close()
    exact, est = targets[None], targets[(5.0, 3.0)]
    assert all(torch.equal(a, b) for a, b in zip(poses[None], poses[(5.0, 3.0)]))  # the same true poses
    assert torch.equal(est[0], est[2]) and not torch.equal(est[0], exact[0]) and not torch.equal(est[0], est[1])
    dxy, yaw = object_shift(u.reference, poses[None][0].numpy().astype(np.float64))
    e_xy, e_yaw = pose_estimate_error([5, ESTIMATE_STREAM], 0.005, np.radians(3.0))  # reset(seed=5): episode seed 5
    moved = transform_reference(u.reference, dxy + e_xy, yaw + e_yaw)
    from adadex.robot import ACTUATED_JOINTS, REFERENCE_JOINTS

    first = moved.qpos[reference_schedule(u.reference, 20)][0, [REFERENCE_JOINTS.index(j) for j in ACTUATED_JOINTS]]
    assert np.abs(est[0][0].numpy() - first).max() < 1e-4
    with pytest.raises(ValueError, match="pose_estimate_noise"):
        make_env(TASK, pose_estimate_noise=(5.0, 3.0))


def test_object_centric_targets_move_with_the_object(ref):
    from adadex.envs import make_env

    env = make_env(TASK, horizon=20, action_mode="residual", object_centric=True)
    u = env.unwrapped
    env.reset(seed=0)  # sigma 0: the reference itself
    base = u.reference_targets().clone()
    assert np.allclose(base[0].numpy(), u._ref_targets0[0].numpy())
    u.set_pose_noise(1.0)
    env.reset(seed=5)
    dxy, yaw = object_shift(u.reference, u.obj_init_pose[0].numpy().astype(np.float64))
    assert np.abs(dxy).max() > 1e-3 or abs(yaw) > 1e-3
    moved = transform_reference(u.reference, dxy, yaw)
    from adadex.envs.registry import reference_schedule

    sched = reference_schedule(u.reference, 20)
    want = moved.qpos[sched[0]][[0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 11, 13, 15]]
    assert np.allclose(u.reference_targets()[0].numpy(), want, atol=1e-5)
    env.close()


def test_edit_search_counts_steps_and_resumes(tmp_path, ref):
    from adadex.algos.edit_search import EditSearch, EditSearchConf, search_env, steps_to
    from adadex.curriculum import Curriculum, CurriculumConfig
    from adadex.envs import EnvSpec

    cfg = EditSearchConf(population=3, elites=1, episodes_per_candidate=1, test_episodes=1, object_centric=True)
    env = search_env(EnvSpec(TASK, horizon=12), 0)
    state = tmp_path / "search_state.json"
    s = EditSearch(env, ref, cfg, Curriculum(CurriculumConfig(mode="direct"), 100), 0, 12, 1.0, state_path=state)
    s.run(30)  # 3 candidates x 12 steps per generation
    assert s.state.generation == 1 and s.state.step == 36 and state.exists()
    row = s.state.rows[-1]
    assert row["episodes"] == 3 and row["sigma"] == 1.0 and 0.0 <= row["test_success_rate"] <= 1.0
    # a new search on the same state file resumes after the saved generation, with the same RNG stream
    s2 = EditSearch(env, ref, cfg, Curriculum(CurriculumConfig(mode="direct"), 100), 0, 12, 1.0, state_path=state)
    assert s2.state.step == 36 and s2.state.mean == s.state.mean
    s2.run(60)
    assert s2.state.generation == 2 and s2.state.step == 72 and len(s2.state.rows) == 2
    assert steps_to(s2.state.rows, "step", 50) == 72 and steps_to(s2.state.rows, "step", 1e9) is None
    with pytest.raises(ValueError, match="elites"):
        EditSearch(env, ref, EditSearchConf(population=2, elites=3), Curriculum(CurriculumConfig(), 1), 0, 12, 0.0)
    env.close()


def test_best_heldout_counts_the_heldout_steps(tmp_path, ref):
    """select=best_heldout: the held-out episodes choose the tested edit, so their steps count toward the
    budget, the curve's step and total_steps; select=last records them without counting (issue 15.2)."""
    from adadex.algos.edit_search import EditSearch, EditSearchConf, search_env
    from adadex.curriculum import Curriculum, CurriculumConfig
    from adadex.envs import EnvSpec

    env = search_env(EnvSpec(TASK, horizon=12), 0)
    try:
        out = {}
        for select in ("last", "best_heldout"):
            cfg = EditSearchConf(population=3, elites=1, episodes_per_candidate=1, test_episodes=2, object_centric=False,
                                 select=select)
            s = EditSearch(env, ref, cfg, Curriculum(CurriculumConfig(mode="fixed"), 100), 0, 12, 0.0)
            s.run(30)
            out[select] = s
        last, best = out["last"], out["best_heldout"]
        assert last.state.step == best.state.step == 36  # one generation each: 3 candidates x 12 steps
        assert last.state.heldout_steps == best.state.heldout_steps == 24  # 2 held-out episodes x 12 steps
        assert last.counted_steps == 36 and last.state.rows[-1]["step"] == 36
        assert best.counted_steps == 60 and best.state.rows[-1]["step"] == 60 and best.state.rows[-1]["train_step"] == 36
        row = best.state.rows[-1]
        assert row["test_cases"] == 1 and row["test_distinct_outcomes"] == 1  # sigma 0: one deterministic case
        best.run(100)  # the budget counts held-out steps too: 60 + 60 >= 100 after the second generation
        assert best.state.generation == 2 and best.counted_steps == 120 and best.state.step == 72
    finally:
        env.close()


def test_best_heldout_generation_picks_the_latest_best():
    from adadex.algos.edit_search import PARAMS, best_heldout_generation, generation_mean

    rows = [{"test_success_rate": v, **{f"mean_{k}": float(i) for k in PARAMS}}
            for i, v in enumerate([0.2, 0.9, float("nan"), 0.5, 0.9, 0.0], start=1)]
    assert best_heldout_generation(rows) == 5
    assert generation_mean(rows[4]).tolist() == [5.0] * len(PARAMS)
    assert best_heldout_generation([{"test_success_rate": float("nan")}]) == 1  # nothing to choose from: the last


def test_export_edited_reference_from_a_search_result(tmp_path, ref, capsys):
    """A search run before searches wrote their artifact: the edited reference is rebuilt from its
    metrics.json on the base reference its reference_hash names; an unknown hash is refused in one line."""
    import json

    from adadex.retarget.__main__ import main as retarget_cli
    from adadex.retarget.edit import export_edited_reference
    from adadex.retarget.reference import RobotReference

    edit = {"approach": 0.01, "lateral": 0.0, "height": 0.0, "squeeze": 0.3, "extra_lift": 0.02, "ramp": 10}
    m = {"exp": "demo_edit_oc", "env": TASK, "seed": 0, "edit": edit, "reference_hash": ref.content_hash(),
         "total_steps": 1234, "first_success_step": 56, "git_commit": "abc"}
    p = tmp_path / "metrics.json"
    p.write_text(json.dumps(m))
    out, where = export_edited_reference(p)
    want = edit_reference(ref, ReferenceEdit(**edit))
    assert out.content_hash() == want.content_hash() and where == str(tmp_path / "edited_reference.npz")
    back = RobotReference.load(where)
    assert back.content_hash() == want.content_hash()
    prov = back.provenance["edit_search"]
    assert prov["total_steps"] == 1234 and prov["base_reference_hash"] == ref.content_hash() and prov["edit"]["squeeze"] == 0.3
    p.write_text(json.dumps({**m, "reference_hash": "0" * 16}))
    assert retarget_cli(["export-edit", str(p)]) == 2
    err = capsys.readouterr().err
    assert "none of mustard_pose1's shipped files" in err and err.count("\n") == 1


def test_diagnoses_are_library_functions_with_a_cli(tmp_path, capsys):
    import json

    from adadex.algos.edit_diagnosis import edit_vs_sigma, main, squeeze_only

    (line,) = squeeze_only(TASK, squeezes=[0.0], episodes=1)
    assert line["diagnosis"] == "squeeze_only" and line["episodes"] == 1 and 0.0 <= line["success_rate"] <= 1.0
    assert line["git_commit"] and line["reference_hash"] and "cpu_count" in line["machine"]
    rows = edit_vs_sigma(TASK, {"approach": 0.01, "squeeze": 0.3}, sigmas=[0.0], episodes=1)
    assert [(r["sigma"], r["start"]) for r in rows] == [(0.0, "fixed"), (0.0, "moved")]
    out = tmp_path / "d.jsonl"
    assert main(["sigma", TASK, '{"squeeze": 0.2}', "--sigmas", "0", "--episodes", "1", "--out", str(out)]) == 0
    lines = [json.loads(x) for x in out.read_text().splitlines()]
    assert len(lines) == 2 and lines[0]["command"].startswith("python -m adadex.algos.edit_diagnosis sigma")
    assert lines[0]["reference"] == "shipped" and lines[0]["start_check"] == "redraw"
    # another reference file and the whole range (no pose drawn again)
    assert main(["sigma", TASK, "{}", "--sigmas", "1", "--episodes", "1", "--reference", "v2", "--start-check", "count",
                 "--out", str(out)]) == 0
    lines = [json.loads(x) for x in out.read_text().splitlines()]
    assert {(ln["reference"], ln["start_check"]) for ln in lines} == {("v2", "count")}
    from adadex.retarget.build import load_kinematic_reference

    assert lines[0]["reference_hash"] == load_kinematic_reference(TASK).content_hash()
    capsys.readouterr()
    assert main(["squeeze", "--tasks", "nope", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "unknown task" in err and err.count("\n") == 1
    assert main(["sigma", TASK, str(tmp_path / "missing.json"), "--out", str(out)]) == 2
    assert "does not exist" in capsys.readouterr().err


def test_reach_diagnosis_maps_the_arm_ik_error_over_the_pose_range(tmp_path, capsys):
    import json

    from adadex.algos.edit_diagnosis import REACH_TOL_MM, main, reach

    lines = reach("mustard_pose1", grid=3)
    poses, summary = lines[:-1], lines[-1]
    assert len(poses) == 27 and summary["diagnosis"] == "reach_summary" and summary["poses"] == 27
    assert {(p["dx_m"], p["dy_m"], p["yaw_deg"]) for p in poses} >= {(0.0, 0.0, 0.0), (0.05, -0.05, 30.0)}
    centre = next(p for p in poses if (p["dx_m"], p["dy_m"], p["yaw_deg"]) == (0.0, 0.0, 0.0))
    assert centre["max_ik_err_mm"] < 1.0  # the unmoved reference is its own IK solution
    assert summary["poses_out_of_reach_before_grasp"] == sum(p["pregrasp_max_ik_err_mm"] > REACH_TOL_MM for p in poses)
    out = tmp_path / "r.jsonl"
    assert main(["reach", "--tasks", "mustard_pose1", "--grid", "2", "--reference", "v4", "--out", str(out)]) == 0
    rows = [json.loads(x) for x in out.read_text().splitlines()]
    assert len(rows) == 9 and rows[0]["reference"] == "v4"
    assert main(["reach", "--tasks", "mustard_pose1", "--grid", "2", "--grasp-yaw", "0", "45", "--out", str(out)]) == 0
    rows = [json.loads(x) for x in out.read_text().splitlines()]
    assert [r["grasp_yaw_deg"] for r in rows if r["diagnosis"] == "reach_summary"] == [0.0, 45.0] and len(rows) == 18
    capsys.readouterr()
    assert main(["reach", "--tasks", "mustard_pose1", "--grid", "1", "--out", str(out)]) == 2
    assert "--grid must be >= 2" in capsys.readouterr().err


def test_cached_tip_corrections_give_the_same_edit(ref):
    """edit_reference keeps the base reference's tip corrections by content hash: a second edit of the same
    reference is bit for bit the edit computed from scratch."""
    import adadex.retarget.edit as edit_mod

    e = ReferenceEdit(approach=0.012, squeeze=0.25, extra_lift=0.01)
    edit_mod._CORRECTIONS.clear()
    fresh = edit_reference(ref, e)
    assert ref.content_hash() in edit_mod._CORRECTIONS
    again = edit_reference(ref, e)
    for f in ("qpos", "fingertip_rel_obj", "hand_base_pose", "object_pose", "ik_err_pos"):
        assert np.array_equal(getattr(fresh, f), getattr(again, f)), f


def test_edit_and_move_is_the_two_step_edit_with_one_ik():
    from adadex.retarget import load_reference
    from adadex.retarget.edit import ReferenceEdit, edit_and_move, edit_reference, transform_reference

    ref = load_reference("mustard_pose1")
    e = ReferenceEdit(approach=0.01, lateral=-0.01, height=0.005, squeeze=0.2, extra_lift=0.02)
    dxy, yaw = np.array([0.03, -0.04]), 0.4
    two = transform_reference(edit_reference(ref, e), dxy, yaw)
    one = edit_and_move(ref, e, dxy, yaw)
    assert np.abs(two.qpos - one.qpos).max() < 1e-3  # rad: both IKs converge to the same joints
    assert np.linalg.norm(two.fingertip_rel_obj[..., :3] - one.fingertip_rel_obj[..., :3], axis=-1).max() < 1e-4  # m
    assert np.allclose(two.object_pose, one.object_pose) and one.ik_err_pos.max() < 1e-4
    same = edit_and_move(ref, ReferenceEdit(), np.zeros(2), 0.0)  # identity: the reference's own joints back
    assert np.abs(same.qpos - ref.qpos).max() < 1e-3
