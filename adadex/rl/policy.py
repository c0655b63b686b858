"""Actor (ProbabilisticActor) and separate critic (ValueOperator), both behind one shared observation
normaliser. The scale is a state-independent learned log-std (common for PPO on continuous control),
mapped through exp with a clamp.

Two action distributions (`action_dist`):
- "normal" ([ours], PPO's default; ManiSkill's PPO baseline does the same): a diagonal Normal
  (TorchRL's IndependentNormal) whose sample is stored as the action and clipped to the action bounds by
  the env's controller. The log-prob is that of the stored, unclipped sample, so the loss recomputes it
  exactly, however far the mean has left the bounds. Deterministic action: the mean (clipped by the env).
- "tanh_normal": TanhNormal squashes samples into the bounds. Its log-prob is recomputed from the squashed
  action through atanh, which loses float32 precision once the pre-tanh sample passes ~|5|: with the mean
  forced to 6 (10) the ratio's KL before any gradient step was 0.13 (203). Kept for the edit policy
  (bounded edits, small means) and for checkpoints trained with it. Deterministic: tanh of the mean.
"""

from __future__ import annotations

import math

import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModule, TensorDictModuleBase
from torch import nn
from torchrl.envs.utils import ExplorationType, exploration_type
from torchrl.modules import MLP, IndependentNormal, ProbabilisticActor, TanhNormal, ValueOperator

from adadex.rl.normalizer import RunningNorm


class _ActorNet(nn.Module):
    """(loc, scale) of the action distribution. With `bounds` (the "normal" distribution) the network works
    in normalised units, [-1, 1] across the action box, and loc / scale are mapped to env units
    (center + half * loc, half * scale), so one init_log_std means the same for a 0.05-rad arm delta and a
    0.1-rad hand delta, as it does under TanhNormal's own rescaling."""

    def __init__(self, norm: RunningNorm, obs_dim: int, act_dim: int, hidden: list[int], init_log_std: float,
                 bounds: tuple[torch.Tensor, torch.Tensor] | None = None) -> None:
        super().__init__()
        self.norm = norm
        self.mlp = MLP(in_features=obs_dim, out_features=act_dim, num_cells=list(hidden), activation_class=nn.Tanh)
        last = [m for m in self.mlp.modules() if isinstance(m, nn.Linear)][-1]
        nn.init.uniform_(last.weight, -1e-3, 1e-3)
        nn.init.zeros_(last.bias)
        self.log_std = nn.Parameter(torch.full((act_dim,), float(init_log_std)))
        self.rescale = bounds is not None
        if bounds is not None:
            low, high = (torch.as_tensor(b, dtype=torch.float32).reshape(-1) for b in bounds)
            self.register_buffer("act_center", (high + low) / 2)
            self.register_buffer("act_half", (high - low) / 2)

    def forward(self, obs: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        loc = self.mlp(self.norm(obs))
        scale = self.log_std.clamp(-5.0, 1.0).exp().expand_as(loc)
        if self.rescale:
            return self.act_center + self.act_half * loc, self.act_half * scale
        return loc, scale


class _CriticNet(nn.Module):
    def __init__(self, norm: RunningNorm, obs_dim: int, hidden: list[int]) -> None:
        super().__init__()
        self.norm = norm
        self.mlp = MLP(in_features=obs_dim, out_features=1, num_cells=list(hidden), activation_class=nn.Tanh)

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        return self.mlp(self.norm(obs))


ACTION_DISTS = ("normal", "tanh_normal")
_LOG_SQRT_2PI = math.log(math.sqrt(2 * math.pi))  # torch's Normal.log_prob constant


def build_policy(
    obs_dim: int,
    action_spec,
    actor_hidden: list[int],
    critic_hidden: list[int],
    init_log_std: float = -0.5,
    norm_obs: bool = True,
    device: str | torch.device = "cpu",
    action_dist: str = "tanh_normal",
) -> tuple[ProbabilisticActor, ValueOperator, RunningNorm]:
    if action_dist not in ACTION_DISTS:
        raise ValueError(f"action_dist must be one of {ACTION_DISTS}, got {action_dist!r}")
    act_dim = action_spec.shape[-1]
    norm = RunningNorm(obs_dim, enabled=norm_obs).to(device)
    low, high = action_spec.space.low.reshape(-1, act_dim)[0], action_spec.space.high.reshape(-1, act_dim)[0]
    bounds = (low, high) if action_dist == "normal" else None
    actor_net = _ActorNet(norm, obs_dim, act_dim, actor_hidden, init_log_std, bounds).to(device)
    if action_dist == "normal":  # unbounded sample; the env's controller clips it to the action bounds
        dist_cls, dist_kwargs = IndependentNormal, {}
    else:
        dist_cls, dist_kwargs = TanhNormal, {"low": low, "high": high}
    actor = ProbabilisticActor(
        TensorDictModule(actor_net, in_keys=["observation"], out_keys=["loc", "scale"]),
        in_keys=["loc", "scale"],
        spec=action_spec,
        distribution_class=dist_cls,
        distribution_kwargs=dist_kwargs,
        return_log_prob=True,
    )
    critic = ValueOperator(_CriticNet(norm, obs_dim, critic_hidden).to(device), in_keys=["observation"])
    return actor, critic, norm


class FastCollectPolicy(TensorDictModuleBase):
    """The actor's exploration forward without the TensorDictModule / ProbabilisticActor layers
    (about 0.5 ms of Python per call at batch 1, a third of a sim step).

    Same network, same `TanhNormal(loc, scale, low, high)`, same `rsample_and_log_prob` draw from the
    global RNG, so the keys it writes ("loc", "scale", "action", "action_log_prob") are bit-identical
    to `actor(td)` under `ExplorationType.RANDOM` (tests/test_rl_fastpath.py). Any other exploration
    type (evaluation's DETERMINISTIC) is handed to the wrapped actor.

    The TanhNormal is built once per batch shape and then re-pointed at each step's loc / scale with
    TorchRL's own `TanhNormal.update` (the transforms depend only on low / high): constructing it
    cost about 0.3 ms per step at batch 1.
    """

    def __init__(self, actor: ProbabilisticActor) -> None:
        super().__init__()
        self.actor = actor
        self.net = actor.module[0].module
        prob = actor.module[-1]
        self.dist_class = prob.distribution_class
        self.dist_kwargs = dict(prob.distribution_kwargs)
        self.log_prob_key = prob.log_prob_key
        self.in_keys = ["observation"]
        self.out_keys = ["loc", "scale", "action", self.log_prob_key]
        self._dist: TanhNormal | None = None

    def _distribution(self, loc: torch.Tensor, scale: torch.Tensor) -> TanhNormal:
        d = self._dist
        if d is None or d.loc.shape != loc.shape or d.loc.dtype != loc.dtype or d.loc.device != loc.device:
            d = self._dist = TanhNormal(loc, scale, **self.dist_kwargs)
        else:
            d.update(loc, scale)
        return d

    def sample(self, obs: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]:
        """(loc, scale, action, log_prob) of one exploration step from the observation."""
        loc, scale = self.net(obs)
        if self.dist_class is TanhNormal:
            action, log_prob = self._distribution(loc, scale).rsample_and_log_prob()
        elif self.dist_class is IndependentNormal and not self.dist_kwargs:
            # IndependentNormal(loc, scale)'s rsample and log_prob written out (torch's Normal: one
            # normal_() draw of loc's shape, loc + eps * scale; the log-density summed over the action):
            # the same ops on the same RNG, without building the distribution and checking its arguments
            eps = torch.empty(loc.shape, dtype=loc.dtype, device=loc.device).normal_()
            action = loc + eps * scale
            log_prob = (-((action - loc) ** 2) / (2 * scale ** 2) - scale.log() - _LOG_SQRT_2PI).sum(-1)
        else:
            d = self.dist_class(loc, scale, **self.dist_kwargs)
            action = d.rsample()
            log_prob = d.log_prob(action)
        return loc, scale, action, log_prob

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        if exploration_type() not in (ExplorationType.RANDOM, None):
            return self.actor(tensordict)
        loc, scale, action, log_prob = self.sample(tensordict.get("observation"))
        tensordict.set("loc", loc)
        tensordict.set("scale", scale)
        tensordict.set("action", action)
        tensordict.set(self.log_prob_key, log_prob)
        return tensordict
