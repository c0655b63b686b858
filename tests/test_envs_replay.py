"""The shipped references replayed open-loop reach their pre-grasp fingertips (the first usability check)."""

import json
import subprocess
import sys

import pytest


@pytest.mark.parametrize("task", ["sugar_pose2", "bleach_pose1"])
def test_shipped_reference_replay_reaches_pregrasp(task):
    from adadex.envs import make_env
    from adadex.envs.replay import replay_reference
    from adadex.retarget import load_reference

    ref = load_reference(task)
    env = make_env(task, reference=ref)
    env.reset(seed=0)
    res = replay_reference(env, ref, env.unwrapped.horizon)
    env.close()
    assert res.pregrasp_tip_err < 0.02  # mean fingertip distance to the pre-grasp frame at sigma = 0 (m)
    assert res.success == (res.max_lift >= 0.2)  # success is the 0.20 m lift, nothing else


def test_replay_cli_rejects_bad_sigma():
    proc = subprocess.run([sys.executable, "-m", "adadex.envs", "replay", "sugar_pose2", "--sigma", "2"],
                          capture_output=True, text=True)
    assert proc.returncode == 2
    assert proc.stderr.strip().count("\n") == 0 and "sigma" in proc.stderr


def test_replay_cli_reports_json():
    proc = subprocess.run([sys.executable, "-m", "adadex.envs", "replay", "mustard_pose1"], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    line = json.loads(proc.stdout.strip().splitlines()[-1])
    assert line["task"] == "mustard_pose1" and line["pregrasp_tip_err_m"] < 0.03
