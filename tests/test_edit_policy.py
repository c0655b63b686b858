"""algo=edit_policy (issue 18): the one-step edit MDP, its reward, and a run that is killed and resumes bit for bit."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch
from hydra import compose

from adadex.config import ConfigError, EditPolicyConf
from adadex.run_config import validate

ENV = "mustard_pose1"
TINY = ["edit_policy.decisions_per_batch=4", "edit_policy.minibatch_size=2", "edit_policy.epochs=1",
        "edit_policy.test_every=1", "edit_policy.test_episodes=1", "eval.episodes=1", "edit_policy.wide_test_scale=0",
        "logger=none"]


@pytest.fixture
def threads():
    n = torch.get_num_threads()
    yield
    torch.set_num_threads(n)


def _cfg(tmp_path, *extra: str):
    return compose("config", overrides=["+exp=edit_policy", f"env={ENV}", "budget.total_steps=400",
                                        f"results_dir={tmp_path}/results", f"runs_dir={tmp_path}/runs", *TINY, *extra])


def test_action_maps_into_the_box_and_table_depth(hydra_ctx):
    from adadex.algos.edit_policy import EditDecisionEnv, table_depth
    from adadex.retarget import load_reference

    conf = EditPolicyConf()

    class _Sim:  # only what the constructor reads
        class unwrapped:  # noqa: N801
            pos_noise_max, yaw_noise_max, success_lift = 0.05, np.deg2rad(30.0), 0.2

    env = EditDecisionEnv(_Sim(), None, conf, 80, 0)
    e = env.edit_of(torch.tensor([1.0, -1.0, 0.0, 2.0, -0.5]))  # out-of-range actions are clipped
    assert (e.approach, e.lateral, e.height, e.squeeze, e.extra_lift) == pytest.approx((0.03, -0.03, 0.0, 0.4, -0.025))
    ref = load_reference(ENV)
    assert table_depth(ref) == 0.0  # the shipped grasp stays above the table
    low = ref.__class__(**{**ref.__dict__, "object_pose": ref.object_pose - np.array([0, 0, 0.3, 0, 0, 0, 0])})
    assert table_depth(low) > 0.05
    with pytest.raises(ConfigError, match="half_range"):
        validate(compose("config", overrides=["+exp=edit_policy", f"env={ENV}", "edit_policy.half_range=[0.1]"]))


@pytest.mark.slow
def test_killed_run_resumes_bit_for_bit(hydra_ctx, tmp_path, threads):
    from adadex.train import train

    whole = train(_cfg(tmp_path / "a"))
    assert whole["status"] == "ok" and whole["algo"] == "edit_policy" and whole["iterations"] >= 2
    assert whole["total_steps"] >= 400 and whole["decisions"] == 4 * whole["iterations"]
    assert whole["heldout_steps_counted"] is False and whole["test_episodes"] == 1 and whole["test_sigma"] == 1.0
    assert whole["test_start_redraws"] >= 0
    assert whole["test_pose_estimate_noise"] == [5.0, 3.0] and whole["test_exact_held_rate"] is not None  # both tests
    assert whole["test_hold_s"] == 2.0 and whole["test_held_at_horizon_rate"] is not None
    failed = train(_cfg(tmp_path / "b", "fail_at_step=1"))  # dies right after the first iteration's checkpoint
    assert failed["status"] == "failed" and "injected failure" in failed["error"]
    # a checkpoint trained on another reference (its shipped file replaced since) is not resumed
    import shutil

    shutil.copytree(tmp_path / "b" / "runs", tmp_path / "c" / "runs")
    (ckpt,) = (tmp_path / "c" / "runs").rglob("edit_policy.pt")
    st = torch.load(ckpt, weights_only=False)
    assert st["reference_hash"] == whole["reference_hash"]
    torch.save({**st, "reference_hash": "0" * 16}, ckpt)
    other = train(_cfg(tmp_path / "c"))
    assert other["status"] == "failed" and "trained on reference 0000000000000000" in other["error"]
    resumed = train(_cfg(tmp_path / "b"))
    assert resumed["resumed_from"] is not None and resumed["resumed_from"] < resumed["total_steps"]
    rows = [json.loads(json.dumps(r)) for r in (whole, resumed)]
    for k in ("total_steps", "test_success_rate", "test_max_lift", "first_success_step", "edit_at_reference_pose"):
        assert rows[0][k] == rows[1][k], k
    a = (tmp_path / "a" / "results" / "single" / "edit_policy" / ENV / "seed_0" / "curve.csv").read_text()
    b = (tmp_path / "b" / "results" / "single" / "edit_policy" / ENV / "seed_0" / "curve.csv").read_text()
    cols = lambda t: [",".join(v for i, v in enumerate(line.split(",")) if i not in drop(t)) for line in t.splitlines()]  # noqa: E731
    drop = lambda t: {i for i, c in enumerate(t.splitlines()[0].split(",")) if c in ("frames_per_s", "wall_clock_s")}  # noqa: E731
    assert cols(a) == cols(b)  # every learning number of every iteration, wall times aside
    from adadex.retarget.edit import EDIT_RULE_NAME, EditRule

    rule = EditRule.load(tmp_path / "a" / "results" / "single" / "edit_policy" / ENV / "seed_0" / EDIT_RULE_NAME)
    got, want = rule.edit_for(np.zeros(2), 0.0).as_dict(), whole["edit_at_reference_pose"]
    assert got.keys() == want.keys() and all(got[k] == pytest.approx(want[k], abs=1e-6) for k in got)
    assert rule.reference_hash == whole["reference_hash"] == whole["edit_rule_reference_hash"]
    # the rule rebuilt from the run's checkpoint (older results)
    from adadex.algos.edit_policy_results import export_rule

    res_dir = tmp_path / "a" / "results" / "single" / "edit_policy" / ENV / "seed_0"
    again = EditRule.load(export_rule(res_dir, runs_dir=tmp_path / "a" / "runs"))
    assert len(again.weights) == len(rule.weights) and all(np.array_equal(x, y) for x, y in zip(again.weights, rule.weights))
    assert np.array_equal(again.init, rule.init) and np.array_equal(again.half, rule.half)
    assert (again.p_max, again.yaw_max, again.ramp, again.reference_hash, again.train_steps, again.first_success_step) == \
        (rule.p_max, rule.yaw_max, rule.ramp, rule.reference_hash, rule.train_steps, rule.first_success_step)
    # the final test again, with the exported rule: the same outcome
    from adadex.algos.edit_policy_results import retest

    out = retest(res_dir, why="test")
    assert out["retest"]["why"] == "test" and out["retest"]["previous"]["test_success_rate"] == whole["test_success_rate"]
    assert out["test_success_rate"] == whole["test_success_rate"] and out["test_episodes"] == whole["test_episodes"]
    assert out["test_max_lift"] == pytest.approx(whole["test_max_lift"], abs=1e-3) and out["test_start_redraws"] >= 0
    again = retest(res_dir, why="twice")
    assert again["retest"]["original"] == out["retest"]["original"] and len(again["retest"]["earlier"]) == 1


def test_edit_rule_is_the_deterministic_policy(hydra_ctx):
    from tensordict import TensorDict
    from torchrl.data import Bounded
    from torchrl.envs.utils import ExplorationType, set_exploration_type

    from adadex.algos.edit_policy import edit_rule_of
    from adadex.rl.policy import build_policy

    torch.manual_seed(0)
    actor, _, _ = build_policy(3, Bounded(-1.0, 1.0, (5,)), [16, 16], [16], norm_obs=False)
    for p in actor.parameters():  # weights that matter (the last layer starts near zero)
        p.data.normal_(0, 0.5)
    conf = EditPolicyConf()
    rule = edit_rule_of(actor, conf.init_mean, conf.half_range, 0.05, np.deg2rad(30.0), conf.ramp, "abc", 0, None)
    for dxy, yaw in (((0.02, -0.03), 0.3), ((-0.05, 0.05), -0.52)):
        obs = torch.tensor([dxy[0] / 0.05, dxy[1] / 0.05, yaw / np.deg2rad(30.0)], dtype=torch.float32)
        with torch.no_grad(), set_exploration_type(ExplorationType.DETERMINISTIC):
            a = actor(TensorDict({"observation": obs}, batch_size=[]))["action"].numpy()
        assert rule.action(np.array(dxy), yaw) == pytest.approx(a, abs=1e-5)


def test_residual_env_replays_the_edit_policy_at_zero_action(hydra_ctx, tmp_path, threads):
    """env.kwargs.edit_rule: at each reset the env applies the rule's edit for the pose and moves the reference; a
    zero residual action then replays what the edit policy's own episode replays (same success and lift), and a
    run on it counts the rule's training steps (pretrain_steps)."""
    from adadex.algos.edit_policy import EditDecisionEnv
    from adadex.algos.edit_search import search_env
    from adadex.envs.spec import EnvSpec
    from adadex.retarget import load_reference
    from adadex.retarget.edit import EditRule
    from adadex.train import train

    ref = load_reference(ENV)
    zero = (np.zeros((4, 3)), np.zeros(4), np.zeros((5, 4)), np.zeros(5))
    # a zero policy: this (non-identity) edit at every pose; the exact pose, as the residual env reads it
    conf = EditPolicyConf(init_mean=[0.01, 0.0, 0.0, 0.1, 0.02], pose_estimate_noise=[0.0, 0.0])
    rule = EditRule(zero, np.array(conf.init_mean), np.array(conf.half_range), 0.05, np.deg2rad(30.0), conf.ramp,
                    ref.content_hash(), train_steps=12_345, first_success_step=678)
    rule.save(tmp_path / "edit_rule.npz")
    seed = 4242
    sim = search_env(EnvSpec(ENV), 0)
    try:
        dec = EditDecisionEnv(sim, ref, conf, 80, seed)
        dec.set_pose_noise(1.0)
        dec.reset()
        _, success, lift, _, _, _ = dec.decide(np.zeros(5))
    finally:
        sim.close()
    res = EnvSpec(ENV, kwargs={"action_mode": "residual", "object_centric": True, "residual_lead": "auto",
                               "edit_rule": str(tmp_path / "edit_rule.npz")}).make(seed=0)
    try:
        res.unwrapped.set_pose_noise(1.0)
        res.reset(seed=seed)
        lifts, succ = [], False
        for _ in range(80):
            _, _, term, trunc, info = res.step(torch.zeros(1, 13))
            lifts.append(float(info["obj_lift"][0]))
            succ = succ or bool(info["success"][0])
            if bool(term[0]) or bool(trunc[0]):
                break
    finally:
        res.close()
    assert succ == success and max(lifts) == pytest.approx(lift, abs=1e-4)
    m = train(compose("config", overrides=["+exp=edit_policy_residual", f"env={ENV}", "budget=smoke", "logger=none",
                                           f"env.kwargs.edit_rule={tmp_path}/edit_rule.npz",
                                           f"results_dir={tmp_path}/results", f"runs_dir={tmp_path}/runs"]))
    assert m["status"] == "ok" and m["pretrain_steps"] == 12_345 and m["pretrain_first_success_step"] == 678
    other = EditRule(zero, np.zeros(5), np.ones(5), 0.05, 0.5, 8, "another-reference")
    other.save(tmp_path / "other.npz")
    with pytest.raises(ValueError, match="was trained on reference another-reference"):
        EnvSpec(ENV, kwargs={"object_centric": True, "edit_rule": str(tmp_path / "other.npz")}).make(seed=0)


def test_missing_edit_rule_is_one_line(hydra_ctx, tmp_path):
    from adadex.run_config import env_kwargs

    cfg = compose("config", overrides=["+exp=edit_policy_residual", f"env={ENV}", f"results_dir={tmp_path}"])
    with pytest.raises(ConfigError, match="no edit rule file .*run that edit policy, \\+exp=edit_policy or \\+exp=edit_policy_yaw, on this env and seed first"):
        env_kwargs(cfg)


def test_edit_fields_are_the_config_params():
    from adadex.config import EDIT_PARAMS
    from adadex.retarget.edit import EDIT_FIELDS, GRASP_YAW, ReferenceEdit, edit_fields

    assert EDIT_FIELDS == EDIT_PARAMS == tuple(f for f in ReferenceEdit.__dataclass_fields__ if f not in ("ramp", GRASP_YAW))
    assert edit_fields(5) == EDIT_FIELDS and edit_fields(6) == EDIT_FIELDS + (GRASP_YAW,)
    with pytest.raises(ValueError, match="5 or 6 values"):
        edit_fields(4)


def test_grasp_yaw_turns_the_hand_about_the_object_and_adds_an_action(hydra_ctx):
    """grasp_yaw turns every hand-base target about the vertical axis through the object's initial centre (the
    distance to that axis and the height are kept; the object's trajectory is not moved); an edit policy with
    grasp_yaw_range > 0 has a sixth action whose edit is +-range at the box edges."""
    from adadex.algos.edit_policy import EditDecisionEnv, edit_box
    from adadex.retarget import load_reference
    from adadex.retarget.edit import ReferenceEdit, _edit_targets, commanded_bases, edit_from_action

    ref = load_reference(ENV)
    base = commanded_bases(ref)
    turned, _ = _edit_targets(ref, ReferenceEdit(grasp_yaw=0.3))
    c = ref.object_pose[0, :3]
    for t in (0, ref.pregrasp_index, ref.num_frames - 1):
        a, b = base[t].translation - c, turned[t].translation - c
        assert np.isclose(np.hypot(a[0], a[1]), np.hypot(b[0], b[1])) and np.isclose(a[2], b[2])
        ang = np.arctan2(b[1], b[0]) - np.arctan2(a[1], a[0])
        assert np.isclose((ang + np.pi) % (2 * np.pi) - np.pi, 0.3)
    assert not ReferenceEdit(grasp_yaw=0.1).is_identity
    conf = EditPolicyConf(grasp_yaw_range=0.5)
    init, half = edit_box(conf)
    assert len(init) == len(half) == 6 and half[-1] == 0.5
    assert edit_from_action(np.r_[np.zeros(5), 1.0], init, half, 8).grasp_yaw == 0.5
    assert edit_box(EditPolicyConf())[1].size == 5

    class _Sim:  # only what the constructor reads
        class unwrapped:  # noqa: N801
            pos_noise_max, yaw_noise_max, success_lift = 0.05, np.deg2rad(30.0), 0.2

    env = EditDecisionEnv(_Sim(), None, conf, 80, 0)
    assert env.action_spec.shape == (6,) and env.edit_of(torch.tensor([0.0] * 5 + [-1.0])).grasp_yaw == -0.5
    with pytest.raises(ConfigError, match="grasp_yaw_range"):
        validate(compose("config", overrides=["+exp=edit_policy", f"env={ENV}", "edit_policy.grasp_yaw_range=-1"]))


def test_yaw_residual_preset_builds_on_the_grasp_yaw_policy(hydra_ctx, tmp_path):
    cfg = compose("config", overrides=["+exp=edit_policy_yaw_residual", f"env={ENV}", "seed=2", f"results_dir={tmp_path}"])
    assert cfg.exp_name == "edit_policy_yaw_residual" and cfg.env.kwargs.action_mode == "residual"
    assert cfg.env.kwargs.edit_rule == f"{tmp_path}/beyond/edit_policy_yaw/{ENV}/seed_2/edit_rule.npz"


def test_skill_residual_preset_builds_on_the_table_iv_skill(hydra_ctx, tmp_path):
    cfg = compose("config", overrides=["+exp=edit_policy_skill_residual", "env=bleach_lying", "seed=0",
                                       f"results_dir={tmp_path}"])
    assert cfg.exp_name == "edit_policy_skill_residual" and cfg.env.kwargs.action_mode == "residual"
    assert cfg.env.kwargs.edit_rule == f"{tmp_path}/skills/edit_policy/bleach_lying/seed_0/edit_rule.npz"


def test_the_policy_reads_a_pose_estimate_drawn_from_the_episode_seed_alone():
    """edit_policy.pose_estimate_noise (issue 35): the observation and the reference's move use the true offset plus
    a Gaussian error of the configured size, the same for an episode's seed whatever ran before; an exact test
    turns it off and puts it back."""
    from adadex.algos.edit_policy import EditDecisionEnv, evaluate_policy
    from adadex.algos.edit_search import search_env
    from adadex.envs.spec import EnvSpec
    from adadex.retarget import load_reference

    ref = load_reference(ENV)
    conf = EditPolicyConf()
    assert conf.pose_estimate_noise == [5.0, 3.0]
    sim = search_env(EnvSpec(ENV), 0)
    try:
        env = EditDecisionEnv(sim, ref, conf, 80, 100)
        env.set_pose_noise(1.0)
        errs, obs = [], []
        for _ in range(40):
            td = env.reset()
            (dxy, yaw), (tdxy, tyaw) = env._shift, env.true_shift
            errs.append([*(dxy - tdxy), yaw - tyaw])
            want = [dxy[0] / env.p_max, dxy[1] / env.p_max, yaw / env.yaw_max]
            assert np.allclose(td["observation"].numpy(), want, atol=1e-6)  # the estimate reaches the policy's input
            obs.append(td["observation"].numpy().copy())
        errs = np.asarray(errs)
        assert 0.003 < errs[:, :2].std() < 0.008 and 0.03 < errs[:, 2].std() < 0.08  # 5 mm, 3 deg (0.052 rad)
        env.seed0, env.next_index = 100, 5  # episode 5 again, after other episodes: the same estimate
        assert np.array_equal(env.reset()["observation"].numpy(), obs[5])
        zero = lambda td: {"action": torch.zeros(5)}  # noqa: E731
        evaluate_policy(env, zero, 1, 1.0, 100, exact=True)
        assert env._shift[0] is not None and np.allclose(env._shift[0], env.true_shift[0])  # exact: no error
        assert env.estimate_noise == (0.005, pytest.approx(np.radians(3.0)))  # and put back afterwards
    finally:
        sim.close()
    with pytest.raises(ConfigError, match="pose_estimate_noise"):
        EditPolicyConf(pose_estimate_noise=[5.0])
