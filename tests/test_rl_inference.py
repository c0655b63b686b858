"""adadex.rl.load_policy on a smoke-trained checkpoint: same deterministic action as the suite's evaluation."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest
import torch
from warm_python import run_python

from adadex.rl import PolicyLoadError, load_policy

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory) -> Path:
    tmp = tmp_path_factory.mktemp("rl_inference")
    cmd = [sys.executable, str(ROOT / "run.py"), "+exp=ours", "env=bleach_bottom", "budget=smoke",
           f"results_dir={tmp}/results", f"runs_dir={tmp}/runs", "logger=none"]
    out = run_python(cmd, cwd=ROOT, timeout=300)
    assert out.returncode == 0, out.stderr[-3000:]
    d = tmp / "runs" / "single" / "ours" / "bleach_bottom" / "seed_0"
    assert (d / "checkpoint.pt").is_file()
    return d


def _eval_actions(run_dir: Path):
    """Rebuild the trainer's actor as PPOTrainer does (the env's own specs) and record, through
    adadex.rl.evaluate.evaluate, the observations and the deterministic actions it takes."""
    from omegaconf import OmegaConf

    from adadex.envs import EnvSpec
    from adadex.rl.checkpoint import load_checkpoint
    from adadex.rl.evaluate import evaluate
    from adadex.rl.policy import build_policy
    from adadex.rl.torchrl_env import make_torchrl_env

    cfg = OmegaConf.load(run_dir / "config.yaml")
    spec = EnvSpec(cfg.env.task, horizon=int(cfg.env.horizon), control_freq=int(cfg.env.control_freq),
                   kwargs={"observe_reward_state": bool(cfg.env.observe_reward_state)})
    env = make_torchrl_env(spec, seed=0)
    try:
        actor, _, norm = build_policy(env.observation_spec["observation"].shape[-1], env.action_spec,
                                      list(cfg.algo.actor_hidden), list(cfg.algo.critic_hidden),
                                      action_dist=str(cfg.algo.action_dist))
        st = load_checkpoint(run_dir / "checkpoint.pt")
        actor.load_state_dict(st["actor"])
        norm.load_state_dict(st["norm"])
        rec: list[tuple[torch.Tensor, torch.Tensor]] = []

        def recording(td):
            td = actor(td)
            rec.append((td["observation"].clone(), td["action"].clone()))
            return td

        evaluate(env, recording, episodes=1, sigma=1.0, seed=1_000_003)
        low, high = env.action_spec.space.low[0], env.action_spec.space.high[0]
    finally:
        env.close()
    return torch.cat([o for o, _ in rec]), torch.cat([a for _, a in rec]), low, high


def test_load_policy_matches_evaluation(run_dir):
    pol = load_policy(run_dir)
    assert pol.spec["version"] == 1 and pol.obs_dim == 125 and pol.act_dim == 13  # + the reward state
    assert pol.observes_reward_state and pol.spec["action_dist"] == "normal"
    assert pol.spec["actor_hidden"] == [32, 32] and pol.task == "bleach_bottom" and pol.horizon == 16
    assert float(pol.norm.count) > 0  # the trained normaliser statistics came back
    obs, act, low, high = _eval_actions(run_dir)
    assert obs.shape[0] == 16 and not torch.equal(act[0], act[-1])
    got = pol.act(obs)
    act = torch.maximum(torch.minimum(act, high), low)  # the Normal's mean, clipped as the env's controller clips it
    assert got.shape == act.shape == (16, 13)
    assert torch.allclose(got, act, rtol=0, atol=1e-7)
    assert torch.allclose(pol.act(obs[3]), act[3], rtol=0, atol=1e-7)  # unbatched [obs_dim] -> [13]
    assert torch.equal(torch.tensor(pol.spec["action_low"]), low)
    assert torch.equal(torch.tensor(pol.spec["action_high"]), high)
    # the file path works too, and the normaliser matters (raw observations give another action)
    assert torch.equal(load_policy(run_dir / "checkpoint.pt").act(obs), got)
    net = pol.actor.module[0].module
    raw = (net.act_center + net.act_half * net.mlp(obs)).clamp(low, high)
    assert not torch.allclose(raw, got, atol=1e-9)
    with pytest.raises(ValueError, match="expects observations of size 125"):
        pol.act(torch.zeros(2, 100))


def test_legacy_checkpoint_without_spec(run_dir, tmp_path):
    st = torch.load(run_dir / "checkpoint.pt", weights_only=False)
    st.pop("policy_spec")
    torch.save(st, tmp_path / "checkpoint.pt")
    obs = torch.randn(5, 125) * 0.1
    old, new = load_policy(tmp_path), load_policy(run_dir)
    assert old.spec["version"] == 0 and old.spec["actor_hidden"] == [32, 32]
    assert torch.equal(old.act(obs), new.act(obs))


def test_bad_paths_one_line(tmp_path):
    (tmp_path / "junk.pt").write_text("not a checkpoint")
    torch.save({"foo": 1}, tmp_path / "other.pt")
    for p, match in ((tmp_path / "missing", "not found"), (tmp_path, "no checkpoint.pt"),
                     (tmp_path / "junk.pt", "cannot read"), (tmp_path / "other.pt", "not an adadex PPO")):
        with pytest.raises(PolicyLoadError, match=match) as e:
            load_policy(p)
        assert "\n" not in str(e.value)


def test_deployment_test_cli_on_a_trained_run(run_dir, tmp_path, capsys):
    """python -m adadex.deploy.estimated_pose on the smoke run's result: its closed-loop held rate is the run's own
    test's (same poses, same policy), the file lands beside metrics.json; a non-PPO result is one line, exit 2."""
    import json

    from adadex.deploy import estimated_pose as dep

    result = run_dir.parents[4] / "results" / "single" / "ours" / "bleach_bottom" / "seed_0"
    m = json.loads((result / "metrics.json").read_text())
    runs = run_dir.parents[4] / "runs"
    assert m["run_dir"].startswith("<runs_dir>/")  # the runs_dir lies outside the repo
    assert dep.main([str(result)]) == 2  # ... so the test must be told where
    assert "--runs-dir" in capsys.readouterr().err
    assert dep.main([str(result), "--runs-dir", str(runs)]) == 0
    out = json.loads((result / dep.OUT_NAME).read_text())
    assert "[deploy-test] ours/bleach_bottom/seed_0: held closed loop" in capsys.readouterr().out
    assert out["episodes"] == m["test_episodes"] == 2 and out["hold_steps"] == m["test_hold_steps"] > 0
    assert out["checkpoint_step"] == 192 and out["pose_estimate_noise"] == [5.0, 3.0]
    assert out["checkpoint"] == m["run_dir"] + "/checkpoint.pt"  # portable, as the run recorded its folder
    h = out["hold_steps"]
    assert out["sigma"] == m["test_sigma"] and out["simulated_steps"] == 2 * (4 * 16 + 3 * h)
    assert out["closed_loop_held_rate"] == m["test_held_rate"]  # the run's own test: same poses, policy and hold
    assert [e["pose"] for e in out["per_episode"]] != [] and out["result_test_held_rate"] == m["test_held_rate"]
    # no error: the estimate's rollout is the exact one, so both deployments agree; --hold-s replaces the run's hold
    assert dep.main([str(result), "--episodes", "1", "--noise", "0", "0", "--hold-s", "0.1", "--runs-dir", str(runs)]) == 0
    zero = json.loads((result / dep.OUT_NAME).read_text())
    assert zero["hold_steps"] == 2 and zero["hold_s"] == 0.1 and zero["episodes"] == 1
    assert zero["deploy_estimate_held_rate"] == zero["deploy_exact_held_rate"]
    assert zero["per_episode"][0]["error_xy_mm"] == [0.0, 0.0]
    capsys.readouterr()
    bad = tmp_path / "edit"
    bad.mkdir()
    (bad / "metrics.json").write_text(json.dumps({"algo": "edit_policy"}))
    assert dep.main([str(bad)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("error:") and "not a PPO result" in err and len(err.splitlines()) == 1
