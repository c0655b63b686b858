"""algo=edit_policy (issue 18): the one-step edit MDP, its reward, and a run that is killed and resumes bit for bit."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch
from hydra import compose

from adadex.config import ConfigError, EditPolicyConf, validate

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
    from adadex.retarget import load_reference
    from adadex.rl.edit_policy import EditDecisionEnv, table_depth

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


def test_killed_run_resumes_bit_for_bit(hydra_ctx, tmp_path, threads):
    from adadex.train import train

    whole = train(_cfg(tmp_path / "a"))
    assert whole["status"] == "ok" and whole["algo"] == "edit_policy" and whole["iterations"] >= 2
    assert whole["total_steps"] >= 400 and whole["decisions"] == 4 * whole["iterations"]
    assert whole["heldout_steps_counted"] is False and whole["test_episodes"] == 1 and whole["test_sigma"] == 1.0
    failed = train(_cfg(tmp_path / "b", "fail_at_step=1"))  # dies right after the first iteration's checkpoint
    assert failed["status"] == "failed" and "injected failure" in failed["error"]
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
