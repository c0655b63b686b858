"""The training fast paths learn exactly what the plain TorchRL paths learn (issue 8, training side).

- FastCollectPolicy (collection actor without the TensorDictModule layers) writes bit-identical
  loc/scale/action/log-prob and leaves the RNG in the same state as `actor(td)`.
- PPOTrainer._update (functional=False ClipPPOLoss, foreach Adam, a replay buffer holding only the
  loss's keys) gives the same parameters and stats as the
  original TensorDictReplayBuffer + functional ClipPPOLoss + for-loop Adam update.
"""

from __future__ import annotations

import types

import pytest
import torch
from omegaconf import OmegaConf
from tensordict import TensorDict
from torchrl.data import Bounded, Composite, LazyTensorStorage, TensorDictReplayBuffer, Unbounded
from torchrl.data.replay_buffers.samplers import SamplerWithoutReplacement
from torchrl.envs.utils import ExplorationType, set_exploration_type
from torchrl.objectives import ClipPPOLoss, ValueEstimators

from adadex.config import PPOConf
from adadex.rl.policy import FastCollectPolicy, build_policy
from adadex.rl.ppo import PPOTrainer

OBS, ACT = 5, 3


def _spec():
    return Bounded(low=-2 * torch.ones(1, ACT), high=torch.ones(1, ACT), shape=(1, ACT))


@pytest.mark.parametrize("dist", ["tanh_normal", "normal"])
@pytest.mark.parametrize("seed", [0, 1])
def test_fast_collect_policy_bit_identical(seed, dist):
    torch.manual_seed(seed)
    actor, _, norm = build_policy(OBS, _spec(), [16, 16], [8], action_dist=dist)
    norm.update(torch.randn(50, OBS))
    fast = FastCollectPolicy(actor)
    obs = torch.randn(1, OBS) * 3
    with set_exploration_type(ExplorationType.RANDOM), torch.no_grad():
        for _ in range(3):
            torch.manual_seed(seed + 10)
            ref = actor(TensorDict(observation=obs, batch_size=[1]))
            r_ref = torch.rand(4)
            torch.manual_seed(seed + 10)
            got = fast(TensorDict(observation=obs, batch_size=[1]))
            r_got = torch.rand(4)
            assert set(ref.keys()) == set(got.keys())
            for k in ref.keys():
                assert torch.equal(ref[k], got[k]), k
            assert torch.equal(r_ref, r_got)
    with set_exploration_type(ExplorationType.DETERMINISTIC), torch.no_grad():
        ref = actor(TensorDict(observation=obs, batch_size=[1]))
        got = fast(TensorDict(observation=obs, batch_size=[1]))
        assert torch.equal(ref["action"], got["action"])


def _reference_update(tr: PPOTrainer, data, algo) -> dict[str, float]:
    """The pre-fast-path PPOTrainer._update, verbatim in its maths."""
    loss = ClipPPOLoss(tr.actor, tr.critic, clip_epsilon=algo.clip_epsilon, entropy_bonus=algo.entropy_coef > 0,
                       entropy_coeff=algo.entropy_coef if algo.entropy_coef > 0 else None,
                       samples_mc_entropy=algo.samples_mc_entropy, critic_coeff=algo.critic_coef,
                       loss_critic_type="l2", normalize_advantage=algo.normalize_advantage, clip_value=algo.clip_value)
    loss.make_value_estimator(ValueEstimators.GAE, gamma=algo.gamma, lmbda=algo.lmbda)
    optim = torch.optim.Adam(loss.parameters(), lr=algo.lr)
    data.set(("next", "reward"), data["next", "reward"] * algo.reward_scale)
    with torch.no_grad():
        loss.value_estimator(data)
    flat = data.reshape(-1)
    rb = TensorDictReplayBuffer(storage=LazyTensorStorage(flat.shape[0]), sampler=SamplerWithoutReplacement(),
                                batch_size=flat.shape[0] // algo.num_minibatches)
    rb.extend(flat)
    sums: dict[str, float] = {}
    for _ in range(algo.epochs * algo.num_minibatches):
        out = loss(rb.sample())
        total = out["loss_objective"] + out["loss_critic"]
        if "loss_entropy" in out.keys():
            total = total + out["loss_entropy"]
        optim.zero_grad(set_to_none=True)
        total.backward()
        if algo.grad_clip == "separate":  # the actor's and the critic's gradients clipped apart
            ga = torch.nn.utils.clip_grad_norm_(list(tr.actor.parameters()), algo.max_grad_norm)
            gc = torch.nn.utils.clip_grad_norm_([p for p in tr.critic.parameters()
                                                 if all(p is not q for q in tr.actor.parameters())], algo.max_grad_norm)
            gn = torch.sqrt(ga ** 2 + gc ** 2)
        else:
            gn = torch.nn.utils.clip_grad_norm_(loss.parameters(), algo.max_grad_norm)
        optim.step()
        for k in ("loss_objective", "loss_critic", "kl_approx", "clip_fraction"):
            sums[k] = sums.get(k, 0.0) + float(out[k].detach().mean())
        sums["grad_norm"] = sums.get("grad_norm", 0.0) + float(gn)
    tr.norm.update(flat["observation"])
    n = algo.epochs * algo.num_minibatches
    return {f"train/{k}": v / n for k, v in sums.items()}


def _fake_env():
    spec = _spec()
    return types.SimpleNamespace(batch_size=torch.Size([1]), action_spec=spec,
                                 observation_spec=Composite(observation=Unbounded(shape=(1, OBS)), shape=(1,)))


def _batch(tr: PPOTrainer, T: int) -> TensorDict:
    g = torch.Generator().manual_seed(5)
    obs = torch.randn(1, T, OBS, generator=g)
    with torch.no_grad(), set_exploration_type(ExplorationType.RANDOM):
        td = tr.actor(TensorDict(observation=obs, batch_size=[1, T]))
    term = torch.zeros(1, T, 1, dtype=torch.bool)
    trunc = torch.zeros(1, T, 1, dtype=torch.bool)
    term[0, 7] = True
    trunc[0, 20] = True
    td["next"] = TensorDict({"observation": torch.randn(1, T, OBS, generator=g),
                             "reward": torch.randn(1, T, 1, generator=g), "done": term | trunc,
                             "terminated": term, "truncated": trunc}, batch_size=[1, T])
    return td


@pytest.mark.parametrize("regime", [
    dict(action_dist="tanh_normal", grad_clip="joint", reward_scale=1.0),  # the update before the regime change
    dict(action_dist="normal", grad_clip="separate", reward_scale=0.01),  # PPOConf's defaults
])
def test_update_matches_replay_buffer_path(regime):
    T = 64
    algo = OmegaConf.structured(PPOConf(epochs=3, num_minibatches=4, actor_hidden=[16, 16], critic_hidden=[16],
                                        target_kl=None, **regime))
    cfg = OmegaConf.create({"algo": algo, "budget": {"rollout_steps": T, "total_steps": 2 * T}})
    torch.manual_seed(0)
    a = PPOTrainer(cfg, _fake_env(), run_dir="/nonexistent")
    init = {k: v.clone() for k, v in a.loss.state_dict().items()}
    data = _batch(a, T)
    b = PPOTrainer(cfg, _fake_env(), run_dir="/nonexistent")
    b.loss.load_state_dict(init)
    torch.manual_seed(123)
    got = a._update(data.clone())
    rng_got = torch.rand(3)
    torch.manual_seed(123)
    ref = _reference_update(b, data.clone(), algo)
    rng_ref = torch.rand(3)
    assert torch.equal(rng_got, rng_ref)  # same RNG consumption: the same minibatch permutations
    for k, v in ref.items():
        assert got[k] == pytest.approx(v, rel=1e-4, abs=1e-6), k
    for (k, pa), (_, pb) in zip(a.loss.state_dict().items(), b.loss.state_dict().items(), strict=True):
        torch.testing.assert_close(pa, pb, rtol=1e-5, atol=1e-6, msg=k)
    torch.testing.assert_close(a.norm.mean, b.norm.mean)
