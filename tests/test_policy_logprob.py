"""The PPO ratio is exactly 1 before any gradient step, also when the action saturates the bounds.

TanhNormal recomputes the log-prob from the squashed action (atanh in float32), which drifts once the
pre-tanh sample passes ~|5|; the Normal policy (algo.action_dist=normal) keeps the unclipped sample."""

from __future__ import annotations

import pytest
import torch
from tensordict import TensorDict
from torchrl.data import Bounded
from torchrl.envs.utils import ExplorationType, set_exploration_type
from torchrl.objectives import ClipPPOLoss

from adadex.rl.policy import FastCollectPolicy, build_policy

OBS = 12
LOW = torch.tensor([-0.05] * 7 + [-0.10] * 6)  # the AdaDex action box (rad per step)


def _spec() -> Bounded:
    return Bounded(low=LOW[None], high=-LOW[None], shape=(1, 13), dtype=torch.float32)


def _kl_before_any_step(dist: str, mean: float) -> tuple[float, float, float]:
    torch.manual_seed(0)
    actor, critic, _ = build_policy(OBS, _spec(), [32], [32], action_dist=dist)
    last = [m for m in actor.module[0].module.mlp.modules() if isinstance(m, torch.nn.Linear)][-1]
    with torch.no_grad():  # the network's output forced to `mean` for every observation
        last.weight.zero_()
        last.bias.fill_(mean)
    n = 512
    td = TensorDict({"observation": torch.randn(n, OBS)}, [n])
    with set_exploration_type(ExplorationType.RANDOM), torch.no_grad():
        td = FastCollectPolicy(actor)(td)  # the collector's actor
    td["advantage"] = torch.randn(n, 1)
    td["value_target"] = torch.randn(n, 1)
    loss = ClipPPOLoss(actor, critic, clip_epsilon=0.2)
    out = loss(td)
    ratio = (actor.get_dist(td).log_prob(td["action"]) - td["action_log_prob"]).exp()
    return float(out["kl_approx"].detach()), float(out["clip_fraction"]), float((ratio - 1).abs().max().detach())


@pytest.mark.parametrize("mean", [6.0, 10.0])
def test_normal_policy_ratio_is_one_at_saturation(mean):
    kl, clipped, ratio_err = _kl_before_any_step("normal", mean)
    assert abs(kl) < 1e-4 and clipped == 0.0 and ratio_err < 1e-4


def test_tanh_normal_drifts_at_saturation():
    """The defect the Normal policy removes (kept as a regression witness of why it is the default)."""
    kl, clipped, _ = _kl_before_any_step("tanh_normal", 10.0)
    assert abs(kl) > 1.0 and clipped > 0.5


def test_normal_policy_acts_in_normalised_units():
    """init_log_std means the same fraction of every joint's bound; the deterministic action is the mean."""
    actor, _, _ = build_policy(OBS, _spec(), [8], [8], init_log_std=-0.5, action_dist="normal")
    td = TensorDict({"observation": torch.zeros(3, OBS)}, [3])
    with set_exploration_type(ExplorationType.DETERMINISTIC), torch.no_grad():
        td = actor(td)
    torch.testing.assert_close(td["scale"][0], (-LOW) * torch.exp(torch.tensor(-0.5)))
    torch.testing.assert_close(td["action"], td["loc"])
