"""TorchRL adapter conventions, GAE bootstrapping / gamma-lambda (TorchRL issue 2462), normaliser."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from tensordict import TensorDict
from torchrl.data import Bounded
from torchrl.envs.utils import check_env_specs
from torchrl.objectives import ClipPPOLoss, ValueEstimators

from adadex.envs import EnvSpec
from adadex.rl.normalizer import RunningNorm
from adadex.rl.policy import build_policy
from adadex.rl.torchrl_env import make_torchrl_env, reward_term_names


@pytest.fixture(scope="module")
def pick_env():
    env = make_torchrl_env(EnvSpec("pickcube", horizon=5, maniskill_id="PickCube-v1"), seed=0)
    yield env
    env.close()


def test_specs_and_truncation(pick_env):
    env = pick_env
    check_env_specs(env)
    td = env.reset()
    steps = []
    for _ in range(7):
        td["action"] = env.action_spec.rand()
        out, td = env.step_and_maybe_reset(td)
        steps.append((out, td.clone()))
    out4, root5 = steps[4]
    # episode of 5 steps: truncated (time limit), not terminated -> GAE bootstraps from the final obs
    assert out4["next", "truncated"].all() and out4["next", "done"].all() and not out4["next", "terminated"].any()
    assert out4["next", "info", "ep_len"].item() == 5
    # "next" keeps the final observation; the root of the following step holds the reset observation
    assert not torch.allclose(out4["next", "observation"], root5["observation"])
    assert not steps[3][0]["next", "done"].any()
    assert steps[5][0]["next", "info", "ep_len"].item() == 1
    for k in ("success", "demo_progress", "contact", "ep_success_once", "ep_demo_progress", "ep_contact_rate"):
        assert k in out4["next", "info"].keys()


def test_adadex_env_info_and_pose_noise():
    from adadex.rewards.config import RewardConfig

    env = make_torchrl_env(EnvSpec("sugar_pose2", reward=RewardConfig(), horizon=4), seed=0)
    try:
        assert env.set_pose_noise(0.5) is True
        td = env.reset()
        td["action"] = env.action_spec.zero()
        out, _ = env.step_and_maybe_reset(td)
        info = out["next", "info"]
        assert "contacts" in info.keys() and info["contacts"].shape[-1] == 5
        names = reward_term_names(env)
        assert names and info["reward_terms"].shape == (1, len(names))
        assert not any(str(k).startswith("reward_terms.") for k in info.keys())
        assert torch.isfinite(out["next", "observation"]).all()
    finally:
        env.close()


def _manual_gae(r, v, v_next, term, done, gamma, lmbda):
    T = len(r)
    adv = np.zeros(T)
    last = 0.0
    for t in reversed(range(T)):
        nonterm = 1.0 - term[t]
        delta = r[t] + gamma * v_next[t] * nonterm - v[t]
        last = delta + gamma * lmbda * (1.0 - done[t]) * last
        adv[t] = last
    return adv


def test_gae_uses_our_gamma_lambda_and_bootstraps_on_truncation():
    spec = Bounded(low=-torch.ones(1, 2), high=torch.ones(1, 2), shape=(1, 2))
    actor, critic, _ = build_policy(3, spec, [8], [8])
    loss = ClipPPOLoss(actor, critic)
    gamma, lmbda = 0.9, 0.7
    loss.make_value_estimator(ValueEstimators.GAE, gamma=gamma, lmbda=lmbda)
    assert float(loss.value_estimator.gamma) == pytest.approx(gamma)
    assert float(loss.value_estimator.lmbda) == pytest.approx(lmbda)
    T = 6
    torch.manual_seed(0)
    obs = torch.randn(1, T, 3)
    nobs = torch.randn(1, T, 3)
    term = torch.zeros(1, T, 1, dtype=torch.bool)
    trunc = torch.zeros(1, T, 1, dtype=torch.bool)
    trunc[0, 2] = True  # time limit: bootstrap from the final observation
    term[0, 4] = True  # true termination: no bootstrap
    done = term | trunc
    r = torch.randn(1, T, 1)
    td = TensorDict({"observation": obs, "action": torch.zeros(1, T, 2),
                     "next": {"observation": nobs, "reward": r, "done": done, "terminated": term, "truncated": trunc}},
                    batch_size=[1, T])
    with torch.no_grad():
        loss.value_estimator(td)
        v = critic(td.select("observation").clone())["state_value"].reshape(-1).numpy()
        vn = critic(TensorDict({"observation": nobs}, [1, T]))["state_value"].reshape(-1).numpy()
    ref = _manual_gae(r.reshape(-1).numpy(), v, vn, term.reshape(-1).float().numpy(),
                      done.reshape(-1).float().numpy(), gamma, lmbda)
    np.testing.assert_allclose(td["advantage"].reshape(-1).numpy(), ref, rtol=1e-4, atol=1e-5)


def test_running_norm_matches_numpy():
    rng = np.random.default_rng(0)
    norm = RunningNorm(3)
    xs = [rng.normal(2.0, 3.0, size=(n, 3)).astype(np.float32) for n in (5, 17, 1, 40)]
    for x in xs:
        norm.update(torch.from_numpy(x))
    allx = np.concatenate(xs)
    np.testing.assert_allclose(norm.mean.numpy(), allx.mean(0), rtol=1e-4)
    np.testing.assert_allclose(norm.var.numpy(), allx.var(0), rtol=1e-3)
    y = norm(torch.from_numpy(allx)).numpy()
    np.testing.assert_allclose(y.mean(0), 0.0, atol=1e-4)
    sd = norm.state_dict()
    other = RunningNorm(3)
    other.load_state_dict(sd)
    assert torch.equal(other.mean, norm.mean) and other.count.item() == len(allx)


@pytest.mark.slow
def test_parallel_env_workers_and_dispatch():
    env = make_torchrl_env(EnvSpec("pickcube", num_envs=2, parallel=True, horizon=3, maniskill_id="PickCube-v1"), seed=0)
    try:
        assert env.batch_size.numel() == 2  # [2, 1]: two workers of one sub-env each
        assert env.set_pose_noise(0.3) == [False, False]  # dispatched to both workers (PickCube has no knob)
        td = env.reset()
        for _ in range(3):
            td["action"] = env.action_spec.rand()
            out, td = env.step_and_maybe_reset(td)
        assert out["next", "truncated"].all() and out["next", "info", "ep_len"].reshape(-1).tolist() == [3.0, 3.0]
    finally:
        env.close()


def test_trainer_logs_each_reward_term_from_the_packed_tensor(tmp_path):
    """info "reward_terms" is one [B, K] leaf; the trainer logs reward/<name> for each column, the batch mean."""
    from pathlib import Path

    from hydra import compose, initialize_config_dir

    from adadex.config import register_configs
    from adadex.rl.ppo import PPOTrainer
    from adadex.run_config import reward_config
    from adadex.run_logger import RunLogger

    register_configs()
    with initialize_config_dir(config_dir=str(Path(__file__).resolve().parents[1] / "conf"), version_base="1.3"):
        cfg = compose("config", overrides=["+exp=ours", "env=sugar_pose2", "budget=smoke", "budget.total_steps=16",
                                           "budget.rollout_steps=16"])
    env = make_torchrl_env(EnvSpec(cfg.env.task, reward=reward_config(cfg), horizon=cfg.env.horizon), seed=0)
    logged: list[dict] = []

    class _Capture(RunLogger):
        def __init__(self) -> None:
            super().__init__(tmp_path, tensorboard=False, progress_bar=False)

        def scalars(self, step, values):
            logged.append(dict(values))

    try:
        tr = PPOTrainer(cfg, env, tmp_path)
        tr.train(_Capture())
        names = reward_term_names(env)
    finally:
        env.close()
    assert logged and names
    row = logged[-1]
    for name in names:
        assert np.isfinite(row[f"reward/{name}"]), name
    assert not any(k.startswith("reward/reward_terms") for k in row)


def _smoke_trainer(tmp_path, *overrides):
    from pathlib import Path

    from hydra import compose, initialize_config_dir

    from adadex.config import register_configs
    from adadex.rl.ppo import PPOTrainer
    from adadex.run_config import reward_config

    register_configs()
    with initialize_config_dir(config_dir=str(Path(__file__).resolve().parents[1] / "conf"), version_base="1.3"):
        cfg = compose("config", overrides=["+exp=ours", "env=sugar_pose2", "budget=smoke", "budget.total_steps=32",
                                           "budget.rollout_steps=32", "algo.epochs=3", "algo.num_minibatches=4",
                                           *overrides])
    env = make_torchrl_env(EnvSpec(cfg.env.task, reward=reward_config(cfg), horizon=cfg.env.horizon), seed=0)
    return PPOTrainer(cfg, env, tmp_path), env


def test_target_kl_stops_the_update_and_reward_scale_reaches_gae(tmp_path, monkeypatch):
    """target_kl: an update stops at the first minibatch whose KL to the collecting policy exceeds it (the
    check is made before that minibatch's step); reward_scale scales the batch's rewards before GAE. The KL
    the loss reports is scripted here: the real first-minibatch KL is 0 only up to float rounding."""
    tr, env = _smoke_trainer(tmp_path, "algo.target_kl=0.5", "algo.reward_scale=0.25")
    try:
        collector = tr._collector()
        data = next(iter(collector))
        collector.shutdown(close_env=False)
        raw = data["next", "reward"].clone()
        real = tr.loss.forward
        kls = iter([0.0, 0.1, 0.2, 0.9] + [0.0] * 32)

        def scripted(batch):
            out = real(batch)
            out.set("kl_approx", torch.full_like(out["kl_approx"], next(kls)))
            return out

        monkeypatch.setattr(tr.loss, "forward", scripted)
        stats = tr._update(data)
        assert stats["train/minibatch_steps"] == 3.0  # the 4th minibatch's KL 0.9 > 0.5: no 4th step
        torch.testing.assert_close(data["next", "reward"], raw * 0.25)
        tr.cfg.algo.target_kl = -1.0  # every minibatch is "too far": stops before the first step
        assert tr._update(data)["train/minibatch_steps"] == 0.0
        tr.cfg.algo.target_kl = None
        assert tr._update(data)["train/minibatch_steps"] == 12.0  # 3 epochs x 4 minibatches
    finally:
        env.close()


def test_returns_to_go_restart_at_each_episode_end():
    from adadex.rl.warmstart import returns_to_go

    r = torch.tensor([1.0, 2.0, 3.0, 4.0, 5.0])
    done = torch.tensor([False, False, True, False, True])
    out = returns_to_go(r, done, 0.5)
    torch.testing.assert_close(out, torch.tensor([1 + 0.5 * (2 + 0.5 * 3), 2 + 0.5 * 3, 3.0, 4 + 0.5 * 5, 5.0]))


def test_warm_start_clones_the_replay_and_counts_its_steps(tmp_path):
    """The cloned policy's actions approach the replay's labels (its loss falls well below the untrained
    policy's); every replay and test step is counted; the warm start survives a checkpoint round trip."""
    from adadex.rl.warmstart import collect_replays, pretrain

    ws = ("algo.warmstart_episodes=3", "algo.warmstart_epochs=30", "algo.warmstart_lr=3e-3", "algo.warmstart_bc_coef=1.0")
    tr, env = _smoke_trainer(tmp_path, *ws)
    try:
        with pytest.raises(ValueError, match="object-centric"):  # blind replays at other poses: refused
            collect_replays(env, 1, 0.2, seed=0, sigma=0.5)
        data, info = collect_replays(env, 2, 0.2, seed=0)
        assert info["steps"] == len(data) == 2 * tr.cfg.env.horizon  # 16-step smoke episodes: no success
        spec = env.action_spec.space
        lo, hi = spec.low.reshape(-1), spec.high.reshape(-1)
        assert bool(((data["action"] >= lo - 1e-6) & (data["action"] <= hi + 1e-6)).all())
        bc0, _ = pretrain(tr.actor, tr.critic, tr.norm, data, epochs=1, lr=0.0, gamma=0.99, reward_scale=1.0, seed=0)
        res = tr.warm_start(env)
        assert res["bc_loss"] < 0.5 * bc0
        assert res["steps"] == 3 * 16 + 16 or res["test_success"]  # replays + one deterministic test episode
        assert tr.step_offset == res["steps"]
        collector = tr._collector()
        batch = next(iter(collector))
        collector.shutdown(close_env=False)
        assert np.isfinite(tr._update(batch)["train/bc_loss"])  # the DAPG-style anchor on the replays
        tr.save()
        tr2, env2 = _smoke_trainer(tmp_path, *ws)
        try:
            tr2.config_hash = tr.config_hash
            assert tr2.maybe_resume("auto") and tr2.warmstart == res and tr2.step_offset == res["steps"]
            assert torch.equal(tr2._demos["target"], tr._demos["target"])  # the anchor survives a resume
        finally:
            env2.close()
    finally:
        env.close()
