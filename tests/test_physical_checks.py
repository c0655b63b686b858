"""Issue 36: physically impossible inputs are refused in one line (exit 2), before any env is built or file written.

An object pose outside the skill's workspace or not resting on the table (adadex.deploy.export.check_workspace), a
lift measured from the object's start on the table (not its absolute z), a checkpoint trained on another task or
horizon than the exported skill, and a malformed edit_rule.npz. Fake envs only (no physics): seconds.
"""

from __future__ import annotations

import json
import re
import sys
from pathlib import Path

import numpy as np
import pytest
import torch
from warm_python import run_python

from adadex.deploy import DeployError, export_trajectory, replay_trajectory
from adadex.deploy.__main__ import main
from adadex.deploy.export import MAX_PLAUSIBLE_LIFT, REST_Z_TOL, WORKSPACE_RANGE_SCALE, check_workspace
from adadex.envs.object_placement import REST_CLEARANCE
from adadex.envs.objects import GraspObject
from adadex.envs.spec import POS_NOISE_MAX, SUCCESS_LIFT, YAW_NOISE_MAX_DEG
from adadex.retarget import load_reference
from adadex.skills import SkillError, SkillLibrary, make_selector
from adadex.skills.library import quat_wxyz_to_matrix
from adadex.skills.protocol import ReplayExecutor, make_executor, run_protocol

ROOT = Path(__file__).resolve().parents[1]
LIB = SkillLibrary.load()
SKILL = LIB.get("bleach_bottom")
START = np.asarray(load_reference("bleach_bottom").object_pose[0], dtype=np.float64)  # the task's start pose
# the standing bottle's origin at rest on the table (half its height + REST_CLEARANCE: 0.1252 m for the stand-in)
REST_Z = float(GraspObject("bleach").rest_z(torch.as_tensor(START[None, 3:], dtype=torch.float32))[0]) + REST_CLEARANCE


def _pose(dx=0.0, dy=0.0, z=REST_Z, yaw=0.0, tilt=0.0) -> np.ndarray:
    """4x4 pose: the task's start pose moved by (dx, dy), tilted by `tilt` about world x, then turned by `yaw` about
    world z (rad); z as given."""
    m = np.eye(4)
    cx, sx = np.cos(tilt), np.sin(tilt)
    m[:3, :3] = quat_wxyz_to_matrix([np.cos(yaw / 2), 0, 0, np.sin(yaw / 2)]) @ np.array(
        [[1, 0, 0], [0, cx, -sx], [0, sx, cx]]) @ quat_wxyz_to_matrix(START[3:])
    m[:3, 3] = [START[0] + dx, START[1] + dy, z]
    return m


def _export_cli(tmp_path: Path, pose: np.ndarray, *extra: str) -> tuple[int, Path]:
    p = tmp_path / "pose.txt"
    np.savetxt(p, pose)
    out = tmp_path / "out"
    return main(["export", "--skill", "bleach_bottom", "--object-pose", str(p), "--out", str(out), "--no-video",
                 *extra]), out


def _one_error_line(err: str) -> str:
    assert err.startswith("error: ") and err.strip().count("\n") == 0, err
    return err


# ---------------------------------------------------------------- 1. the workspace


BAD_POSES = {  # the audit's three poses, and a turn and a tilt the skill never saw
    "under the table": (dict(z=-0.5), "z -0.500 m under the table top"),
    "5 m away": (dict(dx=5.0), "x 5.000 m outside"),
    "floating 0.6 m up": (dict(z=REST_Z + 0.6), "above the table"),
    "turned 60 deg": (dict(yaw=np.deg2rad(60)), "yaw 60.0 deg"),
    "tilted 30 deg": (dict(tilt=np.deg2rad(30)), "tilted 30.0 deg"),
}


@pytest.mark.parametrize("case", list(BAD_POSES))
def test_export_refuses_a_pose_off_the_workspace(tmp_path, capsys, case):
    kw, match = BAD_POSES[case]
    rc, out = _export_cli(tmp_path, _pose(**kw), "--executor", "replay")
    err = _one_error_line(capsys.readouterr().err)
    assert rc == 2 and match in err and "allowed" in err and "bleach_bottom" in err
    assert not out.exists()  # refused before any env was built or file written


def test_the_audit_command_exits_2(tmp_path):
    """The exact command of the audit (z = -0.5 m), as a user runs it: one line naming the pose and the range."""
    p = tmp_path / "pose.txt"
    np.savetxt(p, _pose(z=-0.5))
    r = run_python([sys.executable, "-m", "adadex.deploy", "export", "--skill", "bleach_bottom", "--object-pose",
                    str(p), "--out", str(tmp_path / "o"), "--executor", "replay"], timeout=120, cwd=ROOT)
    err = _one_error_line(r.stderr)
    assert r.returncode == 2 and r.stdout == "" and not (tmp_path / "o").exists()
    assert "(0.000, 0.000, -0.500)" in err.replace("-0.000", "0.000")
    assert f"[{REST_Z - REST_Z_TOL:.3f}, {REST_Z + REST_Z_TOL:.3f}]" in err


def test_workspace_bounds_come_from_the_task():
    """Accepted just inside the range (1.5x the pose noise about the task's start pose, z within REST_Z_TOL of the
    rest height), refused just outside; the object is placed at its rest height."""
    p, yaw = WORKSPACE_RANGE_SCALE * POS_NOISE_MAX, np.deg2rad(WORKSPACE_RANGE_SCALE * YAW_NOISE_MAX_DEG)
    placed = check_workspace(SKILL, _pose(dx=0.99 * p, dy=-0.99 * p, z=REST_Z + 0.9 * REST_Z_TOL, yaw=0.99 * yaw))
    assert abs(placed[2] - REST_Z) < 2e-4 and np.allclose(placed[:2], START[:2] + [0.99 * p, -0.99 * p])
    for kw in (dict(dx=1.01 * p), dict(dy=-1.01 * p), dict(z=REST_Z + 1.1 * REST_Z_TOL), dict(z=REST_Z - 1.1 * REST_Z_TOL),
               dict(yaw=-1.01 * yaw)):
        with pytest.raises(DeployError, match="workspace"):
            check_workspace(SKILL, _pose(**kw))
    lying = LIB.get("bleach_lying")  # the standing pose is not the lying skill's: tilted 90 deg from its start
    with pytest.raises(DeployError, match="tilted 90"):
        check_workspace(lying, _pose())


def test_replay_refuses_a_pose_off_the_workspace(skills_fakes):
    with pytest.raises(DeployError, match="under the table top"):
        replay_trajectory(SKILL, _pose(z=-0.5), np.zeros((81, 17)), env_factory=skills_fakes.fake_factory)


# ---------------------------------------------------------------- 2. the lift, from the start on the table


def _rising_factory(skills_fakes, per_step: float):
    class Rising(skills_fakes.FakeEnv):
        """The object rises `per_step` m at every step, whatever the robot does."""

        def step(self, action):
            out = super().step(action)
            self.obj[2] += per_step
            return out

    return lambda task, seed=None, render_mode=None: Rising(task, seed=seed, render_mode=render_mode)


def test_lift_is_measured_from_the_start_on_the_table(tmp_path, skills_fakes):
    """0.1 m up over 80 steps from a start given 1 cm high: the object starts at its rest height, its final z
    (0.225 m) is above the success height but its lift (0.1 m) is not, so it is not lifted."""
    fake = _rising_factory(skills_fakes, 0.1 / 80)
    zero_ref = lambda name: np.zeros((40, 17))  # noqa: E731  (the hand never closes: only the fake's rise)
    ex = export_trajectory(SKILL, _pose(z=REST_Z + 0.01), tmp_path, executor=ReplayExecutor(zero_ref),
                           env_factory=fake, video=False)
    meta = json.loads((tmp_path / "export.json").read_text())
    z = ex.rollout.obj_pose[:, 2]
    assert abs(meta["start_z_m"] - REST_Z) < 2e-4 and abs(z[0] - REST_Z) < 2e-4  # placed on the table, not 1 cm up
    assert meta["lift_m"] == pytest.approx(0.1, abs=1e-3) and meta["max_lift_m"] == pytest.approx(0.1, abs=1e-3)
    assert z[-1] > SUCCESS_LIFT and meta["lifted"] is False


def test_a_thrown_object_is_not_exported(tmp_path, skills_fakes):
    """PhysX throwing the object (the audit's 570 m) is refused, nothing written."""
    fake = _rising_factory(skills_fakes, 2 * MAX_PLAUSIBLE_LIFT / 80)
    with pytest.raises(DeployError, match="threw the object") as e:
        export_trajectory(SKILL, _pose(), tmp_path / "o", executor=ReplayExecutor(lambda n: np.zeros((40, 17))),
                          env_factory=fake, video=False)
    assert "\n" not in str(e.value) and not (tmp_path / "o").exists()


# ---------------------------------------------------------------- 3. a checkpoint of another task or horizon


def _checkpoint(runs: Path, skill: str, task: str, horizon: int, reference_hash: str | None = None) -> Path:
    """A tiny PPO checkpoint at the manifest's sub-path of `runs`, recording `task`, `horizon` and the reference it
    followed (no training)."""
    from torchrl.data import Bounded

    from adadex.rl.policy import build_policy

    low = torch.full((13,), -0.1)
    actor, _, norm = build_policy(8, Bounded(low=low[None], high=-low[None], shape=(1, 13)), [8], [8])
    spec = {"version": 1, "obs_dim": 8, "act_dim": 13, "action_dist": "tanh_normal", "actor_hidden": [8],
            "critic_hidden": [8], "init_log_std": -0.5, "norm_obs": True, "norm_clip": 10.0,
            "action_low": low.tolist(), "action_high": (-low).tolist(),
            "env": {"name": task, "task": task, "horizon": horizon, "control_freq": 20, "observe_reward_state": True},
            "reference_hash": reference_hash}
    d = runs / LIB.get(skill).checkpoint
    d.mkdir(parents=True)
    torch.save({"actor": actor.state_dict(), "norm": norm.state_dict(), "policy_spec": spec, "global_step": 7},
               d / "checkpoint.pt")
    return d


@pytest.mark.parametrize("task, horizon, names", [
    ("mustard_pose1", 80, ("task mustard_pose1", "task bleach_bottom")),
    ("bleach_bottom", 16, ("horizon 16", "horizon 80")),
])
def test_export_refuses_a_checkpoint_of_another_task(tmp_path, capsys, task, horizon, names):
    _checkpoint(tmp_path / "runs", "bleach_bottom", task, horizon)
    rc, out = _export_cli(tmp_path, _pose(), "--runs-dir", str(tmp_path / "runs"))
    err = _one_error_line(capsys.readouterr().err)
    assert rc == 2 and all(n in err for n in names) and "checkpoint.pt" in err, err
    assert not out.exists()


def test_export_refuses_a_checkpoint_of_another_reference(tmp_path, capsys):
    """A policy trained on another reference of the same task (e.g. an edited one) is not exported on the shipped one."""
    from adadex.retarget import load_reference

    shipped = load_reference("bleach_bottom").content_hash()
    _checkpoint(tmp_path / "runs", "bleach_bottom", "bleach_bottom", 80, reference_hash="0123456789abcdef")
    rc, out = _export_cli(tmp_path, _pose(), "--runs-dir", str(tmp_path / "runs"))
    err = _one_error_line(capsys.readouterr().err)
    assert rc == 2 and "reference 0123456789abcdef" in err and f"reference {shipped}" in err, err
    assert not out.exists()


def test_check_trained_for(tmp_path):
    from adadex.rl import PolicyLoadError, load_policy

    pol = load_policy(_checkpoint(tmp_path, "bleach_bottom", "bleach_bottom", 80))
    pol.check_trained_for("bleach_bottom", 80)
    pol.check_trained_for("bleach_bottom")  # horizon not asked
    with pytest.raises(PolicyLoadError, match="trained with task bleach_bottom, horizon 80; asked for task sugar_pose1, horizon 16"):
        pol.check_trained_for("sugar_pose1", 16)
    pol.spec["env"] = {}  # a checkpoint from before policy_spec recorded its env: nothing to compare
    pol.check_trained_for("sugar_pose1", 16)
    pol.check_trained_for("bleach_bottom", 80, "aaaa")  # records no reference: passes
    pol.spec["reference_hash"] = "bbbb"
    with pytest.raises(PolicyLoadError, match="trained with reference bbbb; asked for reference aaaa"):
        pol.check_trained_for("bleach_bottom", 80, "aaaa")


# ---------------------------------------------------------------- 4. a malformed edit_rule.npz


def _rule_arrays() -> dict[str, np.ndarray]:
    """A well-formed rule's arrays (3 features -> 4 hidden -> the 5-value edit box), as EditRule.save writes them."""
    return {"w0": np.zeros((4, 3)), "w1": np.zeros(4), "w2": np.zeros((5, 4)), "w3": np.zeros(5), "init": np.zeros(5),
            "half": np.full(5, 0.01), "scalars": np.array([0.05, 0.5, 8.0]),
            "reference_hash": np.array(load_reference("bleach_bottom").content_hash()), "steps": np.array([10, -1])}


def _with(**changes) -> dict[str, np.ndarray]:
    a = _rule_arrays()
    for k, v in changes.items():
        if v is None:
            a.pop(k)
        else:
            a[k] = v
    return a


def _nan(shape, at=0):
    a = np.zeros(shape)
    a.flat[at] = np.nan
    return a


MALFORMED = {
    "no half": (_with(half=None), "missing half"),
    "no weights": (_with(w0=None, w1=None, w2=None, w3=None), "missing w0, w1"),
    "a gap in the weights": (_with(w2=None), "w2"),
    "wrong output size": (_with(w2=np.zeros((4, 4)), w3=np.zeros(4)), "output of 4 values"),
    "wrong input size": (_with(w0=np.zeros((4, 2))), "layer 0"),
    "bias of the wrong size": (_with(w1=np.zeros(3)), "layer 0"),
    "box of 7": (_with(init=np.zeros(7), half=np.zeros(7), w2=np.zeros((7, 4)), w3=np.zeros(7)), "edit box"),
    "NaN weight": (_with(w2=_nan((5, 4), 6)), "NaN or inf in w2"),
    "inf in init": (_with(init=np.array([0, 0, np.inf, 0, 0.0])), "NaN or inf in init"),
    "NaN p_max": (_with(scalars=np.array([np.nan, 0.5, 8.0])), "NaN or inf in scalars"),
    "zero yaw range": (_with(scalars=np.array([0.05, 0.0, 8.0])), "yaw_max 0 must be > 0"),
    "scalars of 2": (_with(scalars=np.array([0.05, 0.5])), "'scalars': [2]"),
    "weights as text": (_with(w3=np.array(["a"] * 5)), "not numbers"),
}


@pytest.mark.parametrize("case", list(MALFORMED))
def test_malformed_edit_rule_is_one_line(tmp_path, case):
    from adadex.retarget.edit import EditRule

    arrays, match = MALFORMED[case]
    path = tmp_path / "edit_rule.npz"
    np.savez(path, **arrays)
    with pytest.raises(ValueError, match=re.escape(match)) as e:
        EditRule.load(path)
    assert str(path) in str(e.value) and "\n" not in str(e.value)


def test_well_formed_edit_rule_loads(tmp_path):
    from adadex.retarget.edit import EditRule

    np.savez(tmp_path / "edit_rule.npz", **_rule_arrays())
    rule = EditRule.load(tmp_path / "edit_rule.npz")
    assert rule.problem() is None and rule.action(np.zeros(2), 0.0).shape == (5,)


def test_malformed_edit_rule_in_the_protocol_is_one_line(tmp_path, skills_fakes):
    """The skill protocol's edit-policy executor: a SkillError naming the file (the CLI's exit 2), no result file."""
    folder = SKILL.metrics_path(tmp_path).parent
    folder.mkdir(parents=True)
    np.savez(folder / "edit_rule.npz", **MALFORMED["wrong output size"][0])
    with pytest.raises(SkillError, match="output of 4 values") as e:
        run_protocol(make_selector("offline"), LIB, make_executor("edit_policy", results_root=str(tmp_path)), trials=1,
                     tasks=["T2"], env_factory=skills_fakes.fake_factory, use_images=False, out_dir=tmp_path / "sel")
    assert str(folder / "edit_rule.npz") in str(e.value) and "\n" not in str(e.value)
    assert not (tmp_path / "sel").exists()


def test_malformed_edit_rule_retest_cli_exits_2(tmp_path):
    (tmp_path / "metrics.json").write_text(json.dumps({"algo": "edit_policy"}))
    np.savez(tmp_path / "edit_rule.npz", **MALFORMED["NaN weight"][0])
    r = run_python([sys.executable, "-m", "adadex.algos.edit_policy_results", "retest", str(tmp_path), "--why", "test"],
                   timeout=120, cwd=ROOT)
    err = _one_error_line(r.stderr)
    assert r.returncode == 2 and "NaN or inf in w2" in err and str(tmp_path / "edit_rule.npz") in err
