"""Zero-action and uniform-random baselines (adadex.rl.baselines) and the `make run` headline."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SMALL = ["env.horizon=16", "eval.episodes=2", "logger=none", "sim=cpu", "sim.num_envs=1"]


@pytest.mark.parametrize("policy", ["zero", "random"])
def test_baseline_writes_the_result_contract(tmp_path, policy):
    from adadex.rl.baselines import main

    rc = main(["--policy", policy, "+exp=ours", "env=sugar_pose2", "curriculum=fixed", "eval.sigma=0", "seed=3",
               f"results_dir={tmp_path}", "sweep_name=t", *SMALL])
    assert rc == 0
    out = tmp_path / "t" / f"baseline_{policy}" / "sugar_pose2" / "seed_3"
    m = json.loads((out / "metrics.json").read_text())
    assert m["exp"] == f"baseline_{policy}" and m["status"] == "ok" and m["total_steps"] == 0
    assert m["test_episodes"] == 2 and m["eval_sigma"] == 0.0 and m["baseline_of"] == "ours"
    assert 0.0 <= m["test_demo_progress"] <= 1.0 and len(m["reference_hash"]) == 16
    assert (out / "curve.csv").read_text().startswith("step,")


def test_zero_action_holds_the_start_and_random_moves(tmp_path):
    """The zero-action policy earns the start state's progress (the robot starts on frame 0); random
    actions, seeded, give the same numbers twice."""
    from adadex.rl.baselines import main

    got = {}
    for policy, folder in (("zero", "a"), ("random", "b"), ("random", "c")):
        assert main(["--policy", policy, "+exp=ours", "env=sugar_pose2", "curriculum=fixed", "eval.sigma=0",
                     f"results_dir={tmp_path / folder}", "sweep_name=t", *SMALL]) == 0
        got[folder] = json.loads(next((tmp_path / folder).glob("t/*/sugar_pose2/seed_0/metrics.json")).read_text())
    assert got["a"]["test_demo_progress"] > 0.0
    for k in ("test_demo_progress", "test_contact_rate", "test_return"):
        assert got["b"][k] == got["c"][k]


def test_edit_policy_baselines_use_its_decision_and_test_poses(tmp_path):
    """For algo=edit_policy the baselines are edits: zero = the un-edited reference moved with the object, random =
    a seeded uniform edit in the box; both on the edit policy's own final-test poses (the same numbers twice)."""
    from adadex.rl.baselines import main

    got = {}
    for policy, folder in (("zero", "a"), ("random", "b"), ("random", "c")):
        assert main(["--policy", policy, "+exp=edit_policy_yaw", "env=mustard_pose1", "eval.episodes=2", "env.horizon=16",
                     f"results_dir={tmp_path / folder}", "sweep_name=t", "logger=none"]) == 0
        got[folder] = json.loads((tmp_path / folder / "t" / f"baseline_{policy}" / "mustard_pose1" / "seed_0" /
                                  "metrics.json").read_text())
    a = got["a"]
    assert a["algo"] == "edit_policy_baseline" and a["baseline_of"] == "edit_policy_yaw" and a["test_episodes"] == 2
    assert a["test_sigma"] == 1.0 and a["total_steps"] == 0 and a["test_steps"] > 0 and a["test_start_redraws"] >= 0
    assert got["b"]["test_max_lift"] == got["c"]["test_max_lift"] and got["b"]["test_steps"] == got["c"]["test_steps"]


def test_baseline_bad_input_is_one_line(capsys):
    from adadex.rl.baselines import main

    assert main(["--policy", "zero", "+exp=ours", "env=sugar_pose2", "algo.max_grad_norm=-1"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "max_grad_norm" in err


def _write(path: Path, **m) -> None:
    path.mkdir(parents=True, exist_ok=True)
    (path / "metrics.json").write_text(json.dumps({"status": "ok", "budget": "demo", "test_episodes": 4, **m}))


def test_headline_prints_the_run_the_baseline_and_the_paper(tmp_path):
    from adadex.analysis.headline import headline, main

    _write(tmp_path / "single" / "ours" / "sugar_pose2" / "seed_0", total_steps=1000, eval_sigma=1.0,
           test_success_rate=0.25, test_demo_progress=0.3, test_contact_rate=0.1)
    _write(tmp_path / "single" / "baseline_zero" / "sugar_pose2" / "seed_0", total_steps=0, eval_sigma=1.0,
           test_success_rate=0.0, test_demo_progress=0.05, test_contact_rate=0.0)
    text = headline(tmp_path, "ours", "sugar_pose2")
    lines = text.splitlines()
    assert len(lines) == 3 and "lifted at some step 25 %" in lines[0] and "demo progress 0.050" in lines[1]
    assert "98.61 %" in lines[2]  # the paper's Table I number for ours on sugar_pose2
    assert main(["--results", str(tmp_path / "nothing"), "--exp", "ours", "--env", "sugar_pose2"]) == 2
    # a preset the paper has no row for, beside the paper row named; one deterministic case said as such
    _write(tmp_path / "single" / "ours_warmstart" / "mustard_pose1" / "seed_0", total_steps=1000, eval_sigma=0.0,
           test_success_rate=1.0, test_demo_progress=0.9, test_contact_rate=0.1, test_cases=1)
    lines = headline(tmp_path, "ours_warmstart", "mustard_pose1", paper_exp="ablation_full").splitlines()
    assert "4 episodes of 1 deterministic case" in lines[0] and "lifted at some step 100 %" in lines[0]
    assert "n/a" in lines[1] and "ablation_full" in lines[2] and "79.84 %" in lines[2]
    # the held rate first where the run measured it
    _write(tmp_path / "single" / "ours" / "cracker_pose2" / "seed_0", total_steps=1000, eval_sigma=1.0,
           test_success_rate=0.5, test_held_rate=0.25, test_demo_progress=0.3, test_contact_rate=0.1)
    assert "held 25 %, lifted at some step 50 %" in headline(tmp_path, "ours", "cracker_pose2")
    # a paper row asked for by name that the paper does not have: one line, exit 2
    assert main(["--results", str(tmp_path), "--exp", "ours", "--env", "sugar_pose2", "--paper-exp", "nonsense"]) == 2
    # an edit policy (`make run`): no demo progress or contact rate, its wide test, the zero-edit baseline
    _write(tmp_path / "single" / "edit_policy_yaw" / "mustard_pose1" / "seed_0", total_steps=25_000, test_sigma=1.0,
           test_success_rate=1.0, test_held_rate=0.95, test_wide_held_rate=0.75, test_wide_scale=1.5)
    _write(tmp_path / "single" / "baseline_zero" / "mustard_pose1" / "seed_0", total_steps=0, test_sigma=1.0,
           test_success_rate=0.7, test_held_rate=0.65, algo="edit_policy_baseline")
    lines = headline(tmp_path, "edit_policy_yaw", "mustard_pose1", paper_exp="ours").splitlines()
    assert lines[0].endswith("held 95 %, lifted at some step 100 %") and "held 75 %" in lines[1] and "1.5 x" in lines[1]
    assert lines[2].startswith("  zero-edit baseline") and lines[2].endswith("held 65 %, lifted at some step 70 %")
    assert "61.45 %" in lines[3]
    # issue 35: the hold and the pose estimate are said, the exact-pose rate beside the estimate's
    _write(tmp_path / "single" / "edit_policy_yaw" / "mustard_pose1" / "seed_0", total_steps=25_000, test_sigma=1.0,
           test_success_rate=1.0, test_held_rate=0.9, test_hold_s=2.0, test_pose_estimate_noise=[5.0, 3.0],
           test_exact_held_rate=0.95)
    lines = headline(tmp_path, "edit_policy_yaw", "mustard_pose1", paper_exp="ours").splitlines()
    assert lines[0].endswith("held 90 % (after a 2 s hold), lifted at some step 100 %")
    assert "pose estimate (5 mm / 3 deg error)" in lines[1] and lines[1].endswith("with the exact pose: held 95 %")


def test_make_run_prints_the_headline_beside_the_zero_baseline():
    dry = subprocess.run(["make", "-n", "run", f"PY={sys.executable}"], cwd=ROOT, capture_output=True, text=True, timeout=60)
    lines = dry.stdout.splitlines()
    at = {k: next(i for i, ln in enumerate(lines) if k in ln)
          for k in (" run.py ", "adadex.rl.baselines --policy zero", "adadex.analysis.headline")}
    assert at[" run.py "] < at["adadex.rl.baselines --policy zero"] < at["adadex.analysis.headline"]
