"""The shipped references replayed open-loop reach their pre-grasp fingertips (the first usability check)."""

import json
import sys

import pytest
from warm_python import run_python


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
    proc = run_python([sys.executable, "-m", "adadex.envs", "replay", "sugar_pose2", "--sigma", "2"])
    assert proc.returncode == 2
    assert proc.stderr.strip().count("\n") == 0 and "sigma" in proc.stderr


def test_replay_cli_reports_json():
    proc = run_python([sys.executable, "-m", "adadex.envs", "replay", "mustard_pose1"])
    assert proc.returncode == 0, proc.stderr
    line = json.loads(proc.stdout.strip().splitlines()[-1])
    assert line["task"] == "mustard_pose1" and line["pregrasp_tip_err_m"] < 0.03


class _LiftScriptEnv:
    """A stand-in sim for replay_trace: the object's lift follows `lift(t)`; success (>= 0.20 m) terminates, as
    AdaDexGraspEnv's raw episode does; the horizon truncates."""

    def __init__(self, lift, horizon: int) -> None:
        import types

        import numpy as np
        import torch

        self.lift, self.horizon, self.t = lift, horizon, 0
        self.action_space = types.SimpleNamespace(low=-np.ones(13), high=np.ones(13))
        agent = types.SimpleNamespace(actuated_targets=lambda: torch.zeros(1, 13))
        self.unwrapped = types.SimpleNamespace(control_freq=20, agent=agent)

    def step(self, action):
        import torch

        self.t += 1
        z = float(self.lift(self.t))
        ok = torch.tensor([z >= 0.20])
        info = {"tip_rel_obj": torch.zeros(1, 5, 7), "contacts": torch.ones(1, 5, dtype=torch.bool),
                "obj_lift": torch.tensor([z]), "success": ok, "fail": torch.tensor([False])}
        return None, None, ok.clone(), torch.tensor([self.t >= self.horizon]), info


@pytest.mark.parametrize("drops, held", [(False, True), (True, False)])
def test_full_horizon_replay_measures_held_and_keeps_the_rest(drops, held):
    """A full-horizon replay runs on past the success to the horizon and says whether the object stayed up;
    success, max lift and the tip error are those of the replay that stops at the success."""
    from adadex.envs.replay import replay_reference, replay_trace
    from adadex.retarget import load_reference

    ref = load_reference("mustard_pose1")

    def lift(t):  # the target at step 40, higher later, dropped at step 60 when `drops`
        return 0.0 if drops and t >= 60 else min(0.30, 0.20 * t / 40)

    stop = replay_reference(_LiftScriptEnv(lift, 80), ref, 80)
    full = replay_reference(_LiftScriptEnv(lift, 80), ref, 80, full_horizon=True)
    assert stop.held is None and full.held is held
    assert (full.success, full.max_lift, full.pregrasp_tip_err) == (stop.success, stop.max_lift, stop.pregrasp_tip_err)
    assert stop.success and stop.max_lift == pytest.approx(0.20)
    assert len(replay_trace(_LiftScriptEnv(lift, 80), ref, 80).lift) == 40
    assert len(replay_trace(_LiftScriptEnv(lift, 80), ref, 80, full_horizon=True).lift) == 80
