"""The training MDP prefers lifting and holding to hovering; tests report the held rate (docs/experiments.md).

A scripted stand-in for the ManiSkill env (fixed lift schedule, the project's GraspReward on it) runs through
the real TorchRL adapter and TorchRL's GAE, so the return compared is the one PPO's critic is trained on.
"""

from __future__ import annotations

import types

import pytest
import torch
from tensordict import TensorDict
from torchrl.objectives.value.functional import generalized_advantage_estimate

from adadex.rewards import RewardConfig
from adadex.rewards.contact import grasp_gate
from adadex.rewards.height import height_reward
from adadex.rl.evaluate import evaluate
from adadex.rl.torchrl_env import ManiSkillTorchRLEnv

HORIZON = 80
SUCCESS_LIFT = 0.20


class ScriptedLiftEnv:
    """One sub-env whose object lift follows `lift(t)` (m) with every finger in contact. Its reward is the
    paper's R_c (1 + R_h) (the trajectory term is zero: no fingertip frame is matched), at the project's
    scales; success and termination follow AdaDexGraspEnv (terminated = success)."""

    num_envs = 1

    def __init__(self, lift) -> None:
        self.lift = lift
        self.cfg = RewardConfig()
        self.t = 0
        box = types.SimpleNamespace(low=-torch.ones(2).numpy(), high=torch.ones(2).numpy())
        self.single_action_space = box
        self.action_space = types.SimpleNamespace(seed=lambda s: None, low=box.low, high=box.high)
        self.unwrapped = self

    def _obs(self) -> torch.Tensor:
        return torch.tensor([[float(self.lift(self.t)), self.t / HORIZON]])

    def reset(self, seed=None, options=None):
        self.t = 0
        return self._obs(), {}

    def step(self, action):
        self.t += 1
        lift = torch.tensor([float(self.lift(self.t))])
        contacts = torch.ones(1, 5, dtype=torch.bool)
        c = self.cfg
        r_h = height_reward(lift, c.height_scale, c.target_height, c.success_bonus)
        reward = grasp_gate(contacts).float() * c.contact_reward * (1 + r_h)
        success = lift >= SUCCESS_LIFT
        info = {"success": success, "obj_lift": lift, "contacts": contacts, "demo_progress": torch.zeros(1)}
        return self._obs(), reward, success.clone(), torch.zeros(1, dtype=torch.bool), info

    def close(self):
        pass


def lifts_and_holds(t: int) -> float:  # reaches the 0.20 m target at step 40, then 0.25 m, and stays there
    return min(0.25, 0.20 * t / 40)


def hovers(t: int) -> float:  # rises to 0.19 m by step 40 and stays just below the target
    return min(0.19, 0.19 * t / 40)


def lifts_then_drops(t: int) -> float:  # above the target from step 40, dropped back to the table at step 60
    return lifts_and_holds(t) if t < 60 else 0.0


def _rollout(lift, stop_at_success: bool) -> TensorDict:
    env = ManiSkillTorchRLEnv(ScriptedLiftEnv(lift), horizon=HORIZON, stop_at_success=stop_at_success)
    td = env.reset()
    steps = []
    for _ in range(HORIZON):
        td["action"] = torch.zeros(1, 2)
        out, td = env.step_and_maybe_reset(td)
        steps.append(out.clone())
        if bool(out["next", "done"].any()):
            break
    return torch.stack(steps, dim=1)  # [1, T]


def _training_return(lift, stop_at_success: bool, gamma: float = 0.99) -> float:
    """The value target of the first state under PPO's estimator (GAE with lambda = 1 and a zero critic:
    the discounted return of the episode as the adapter cuts it; a terminated step bootstraps nothing)."""
    data = _rollout(lift, stop_at_success)
    nxt = data["next"]
    zeros = torch.zeros_like(nxt["reward"])
    _, target = generalized_advantage_estimate(gamma, 1.0, zeros, zeros, nxt["reward"], nxt["done"],
                                               nxt["terminated"])
    return float(target[0, 0])


def test_holding_beats_hovering_under_the_training_targets():
    held = _training_return(lifts_and_holds, stop_at_success=False)
    hover = _training_return(hovers, stop_at_success=False)
    assert held > hover * 1.5, (held, hover)


def test_success_that_ends_the_episode_was_worth_less_than_hovering():
    """The defect the full-horizon episode removes: ending at success cuts the return the hover keeps."""
    ended = _training_return(lifts_and_holds, stop_at_success=True)
    hover = _training_return(hovers, stop_at_success=True)
    assert ended < hover, (ended, hover)


def test_full_horizon_episode_terminates_only_on_failure():
    data = _rollout(lifts_and_holds, stop_at_success=False)
    assert data.shape[1] == HORIZON
    assert not bool(data["next", "terminated"].any())
    assert bool(data["next", "truncated"][0, -1])
    ended = _rollout(lifts_and_holds, stop_at_success=True)
    assert ended.shape[1] == 40 and bool(ended["next", "terminated"][0, -1])


class _ZeroActor:
    def __call__(self, td):
        td["action"] = torch.zeros(*td.batch_size, 2)
        return td


@pytest.mark.parametrize("lift, once, held", [(lifts_and_holds, 1.0, 1.0), (lifts_then_drops, 1.0, 0.0),
                                              (hovers, 0.0, 0.0)])
def test_test_protocol_reports_held_beside_lifted_once(lift, once, held):
    env = ManiSkillTorchRLEnv(ScriptedLiftEnv(lift), horizon=HORIZON, stop_at_success=False)
    res = evaluate(env, _ZeroActor(), episodes=2, sigma=0.0)
    assert res["test_success_rate"] == once
    assert res["test_held_rate"] == held
    assert res["test_episode_len"] == HORIZON


def test_held_rate_is_not_reported_when_episodes_stop_at_success():
    env = ManiSkillTorchRLEnv(ScriptedLiftEnv(lifts_then_drops), horizon=HORIZON, stop_at_success=True)
    res = evaluate(env, _ZeroActor(), episodes=1, sigma=0.0)
    assert res["test_success_rate"] == 1.0 and res["test_held_rate"] is None


def test_the_test_protocol_builds_no_autograd_graph():
    """evaluate runs under no_grad: an actor with parameters hands the env actions that need no gradient (a
    built-in ManiSkill agent calls numpy() on them; PickCube-v1 failed there)."""
    seen = []
    base = ScriptedLiftEnv(hovers)
    step = base.step
    base.step = lambda a: (seen.append(bool(a.requires_grad)), step(a))[1]
    lin = torch.nn.Linear(2, 2)

    def actor(td):
        td["action"] = lin(td["observation"])
        return td

    evaluate(ManiSkillTorchRLEnv(base, horizon=HORIZON, stop_at_success=False), actor, episodes=1, sigma=0.0)
    assert seen and not any(seen)


def test_a_run_says_its_step_budget_and_rounding(tmp_path):
    """budget.total_steps below one batch runs one whole batch, and the run says so before it starts."""
    import sys
    from pathlib import Path

    from warm_python import run_python

    root = Path(__file__).resolve().parents[1]
    cmd = [sys.executable, str(root / "run.py"), "+exp=ours", "env=mustard_pose1", "budget=smoke",
           "budget.total_steps=10", "logger=none", f"results_dir={tmp_path}/results", f"runs_dir={tmp_path}/runs"]
    out = run_python(cmd, cwd=root, timeout=300)
    assert out.returncode == 0, out.stderr[-2000:]
    lines = [ln for ln in out.stdout.splitlines() if ln.startswith("[run]")]
    assert lines[0].startswith("[run] budget smoke: 32 env steps, 1 batches of 32 "
                               "(budget.total_steps 10 rounded up to whole batches); time on this machine unknown")
    assert lines[-1].startswith("[run] ours/mustard_pose1/seed_0: test_success_rate=")
