"""Zero-action and uniform-random baselines, evaluated by the very protocol and env a trained policy gets.

Every learning result stands beside these two: a zero-action policy shows what the env's
start state alone earns (the robot starts on the reference's first frame, within eps of its first
frames), a uniform-random one what undirected motion earns. Both run through `adadex.rl.evaluate` on
the env that `run.py` would build for the same overrides, and write the same result contract
(`results/<sweep>/baseline_<policy>/<env>/seed_<k>/metrics.json` + curve.csv), so tables and curves
read them like any run.

    python -m adadex.rl.baselines --policy zero +exp=ours env=mustard_pose1 curriculum=fixed eval.sigma=0
    python -m adadex.rl.baselines --policy random +exp=ours env=mustard_pose1 eval.sigma=1 seed=1
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase

POLICIES = ("zero", "random")


class ConstantActionPolicy(TensorDictModuleBase):
    """Writes the same action (zeros: "hold the current joint targets") for every sub-env."""

    in_keys = ["observation"]
    out_keys = ["action"]

    def __init__(self, action_spec) -> None:
        super().__init__()
        self.action_spec = action_spec

    def forward(self, td: TensorDictBase) -> TensorDictBase:
        td.set("action", torch.zeros(td.batch_size + self.action_spec.shape[-1:], dtype=self.action_spec.dtype))
        return td


class UniformRandomPolicy(TensorDictModuleBase):
    """Uniform actions inside the action bounds, from its own seeded generator (episodes are repeatable)."""

    in_keys = ["observation"]
    out_keys = ["action"]

    def __init__(self, action_spec, seed: int) -> None:
        super().__init__()
        self.low = action_spec.space.low.flatten()
        self.high = action_spec.space.high.flatten()
        self.gen = torch.Generator().manual_seed(int(seed))

    def forward(self, td: TensorDictBase) -> TensorDictBase:
        shape = td.batch_size + self.low.shape
        u = torch.rand(shape, generator=self.gen)
        td.set("action", (self.low + u * (self.high - self.low)).to(torch.float32))
        return td


def make_policy(name: str, env, seed: int) -> TensorDictModuleBase:
    if name == "zero":
        return ConstantActionPolicy(env.action_spec)
    if name == "random":
        return UniformRandomPolicy(env.action_spec, seed)
    raise ValueError(f"unknown baseline policy {name!r}; known: {', '.join(POLICIES)}")


def run_baseline(cfg, policy: str) -> dict:
    """Evaluate `policy` on the env of `cfg` (cfg.eval.sigma, cfg.eval.episodes or budget.eval_episodes)
    and write the result contract; returns the metrics. For `algo=edit_policy` the baseline is the edit
    policy's decision (`run_edit_baseline`)."""
    from adadex.rl.evaluate import eval_hold_s, evaluate, protocol_seed
    from adadex.rl.torchrl_env import env_factory
    from adadex.run_config import eval_episode_count, eval_pose_split, validate

    validate(cfg)
    torch.set_num_threads(1)
    if cfg.algo.name == "edit_policy":
        return run_edit_baseline(cfg, policy)
    t0 = time.time()
    env = env_factory(cfg, int(cfg.seed))()
    try:
        test = evaluate(env, make_policy(policy, env, int(cfg.seed)), eval_episode_count(cfg), float(cfg.eval.sigma),
                        deterministic=True, seed=protocol_seed(int(cfg.seed), eval_pose_split(cfg)), hold_s=eval_hold_s(cfg.eval, env))
        ref = env_reference(env)
    finally:
        env.close()
    row = {"step": 0, "success_rate": test["test_success_rate"], "sigma": float(cfg.eval.sigma),
           "demo_progress": test["test_demo_progress"], "contact_rate": test["test_contact_rate"]}
    return write_baseline(cfg, policy, t0, ref, row, {
        **test, "reward_kind": cfg.reward.kind, "curriculum_mode": cfg.curriculum.mode,
        "evaluation_steps": int(round((test["test_episode_len"] + test["test_hold_steps"]) * test["test_episodes"]))})


def write_baseline(cfg, policy: str, t0: float, ref, row: dict, fields: dict) -> dict:
    """Write a baseline's result contract (results/<sweep>/baseline_<policy>/<env>/seed_<k>: metrics.json with the
    provenance every baseline records, plus `fields`; one curve row `row`) and return its metrics."""
    from adadex.provenance import git_commit, machine, versions
    from adadex.results import claim_result_dir, release_result_dir, result_dir, write_results
    from adadex.run_identity import config_hash

    exp = f"baseline_{policy}"
    metrics = {
        "exp": exp, "env": cfg.env.name, "seed": int(cfg.seed), "budget": cfg.budget.name, "sweep": cfg.sweep_name,
        "status": "ok", "total_steps": 0, **fields, "wall_clock_s": time.time() - t0,
        "git_commit": git_commit(), "machine": machine(), "versions": versions(), "config_hash": config_hash(cfg),
        "baseline_policy": policy, "baseline_of": cfg.exp_name, "eval_sigma": float(cfg.eval.sigma),
        "reference_hash": ref.content_hash() if ref is not None else None,
    }
    out = Path(result_dir(cfg.results_dir, cfg.sweep_name, exp, cfg.env.name, int(cfg.seed)))
    # locked and written as one unit like a training result; a baseline of any exp may replace another's
    # (a zero / random policy does not depend on the algorithm's config), so no config check here
    lock = claim_result_dir(out, "config_hash", metrics["config_hash"], overwrite=True)
    try:
        write_results(out, metrics, [row])
    finally:
        release_result_dir(lock)
    return metrics


def run_edit_baseline(cfg, policy: str) -> dict:
    """The edit policy's baselines, by its own final-test protocol (the same 20 poses, seeds final_test_seed):
    "zero" = action 0, the reference's own grasp moved with the object (no edit); "random" = a uniform action in
    [-1, 1]^n, i.e. a random edit in the policy's box, per episode. Result: results/<sweep>/baseline_<policy>/..."""
    from adadex.algos.edit_policy import EditDecisionEnv, evaluate_policy, policy_conf
    from adadex.algos.edit_search import final_test_seed, replay_lead_of, search_env
    from adadex.run_config import env_spec, eval_episode_count, eval_hold_steps, eval_pose_split

    if policy not in POLICIES:
        raise ValueError(f"unknown baseline policy {policy!r}; known: {', '.join(POLICIES)}")
    t0 = time.time()
    conf = policy_conf(cfg)
    seed, sigma, n = int(cfg.seed), float(cfg.eval.sigma), eval_episode_count(cfg)
    split, hold = eval_pose_split(cfg), eval_hold_steps(cfg)
    test_seed = final_test_seed(seed, split)
    sim = search_env(env_spec(cfg), seed)
    try:
        env = EditDecisionEnv(sim, sim.unwrapped.reference, conf, int(cfg.env.horizon), test_seed,
                              replay_lead_of(conf, int(cfg.env.control_freq)))
        gen = torch.Generator().manual_seed(seed)
        dim = env.action_spec.shape[-1]

        def actor(td):
            a = torch.zeros(dim) if policy == "zero" else torch.rand(dim, generator=gen) * 2 - 1
            return {"action": a}

        t = evaluate_policy(env, actor, n, sigma, test_seed, full_horizon=True, hold_steps=hold)
        ref, redraws = sim.unwrapped.reference, sim.unwrapped.start_redraws_total
        violations = sim.unwrapped.start_violations_total
    finally:
        sim.close()
    return write_baseline(cfg, policy, t0, ref, {"step": 0, "success_rate": t.success_rate, "sigma": sigma}, {
        "test_success_rate": t.success_rate, "test_held_rate": t.held_rate, "test_max_lift": t.max_lift,
        "test_held_at_horizon_rate": t.held_at_horizon_rate, "test_hold_s": hold / int(cfg.env.control_freq),
        "test_pose_estimate_noise": [float(v) for v in conf.pose_estimate_noise], "test_pose_split": split,
        "test_held_episodes": t.held_episodes,
        "test_episodes": t.episodes, "test_sigma": sigma, "test_cases": 1 if sigma == 0.0 else t.episodes,
        "test_steps": t.steps, "test_start_redraws": int(redraws),
        "test_start_violations": int(violations), "algo": "edit_policy_baseline", "object_centric": True,
        "evaluation_steps": t.steps})


def env_reference(env):
    """The RobotReference behind a (wrapped) AdaDex TorchRL env, or None."""
    for attr in ("base_env", "_env", "env"):
        inner = getattr(env, attr, None)
        if inner is not None and inner is not env:
            found = env_reference(inner)
            if found is not None:
                return found
    u = getattr(env, "unwrapped", None)
    return getattr(u, "reference", None)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m adadex.rl.baselines", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--policy", choices=POLICIES, required=True)
    ap.add_argument("overrides", nargs="*", help="Hydra overrides, as for run.py")
    args = ap.parse_args(argv)
    from hydra import compose, initialize_config_dir

    from adadex.config import ConfigError, register_configs

    register_configs()
    conf = Path(__file__).resolve().parents[2] / "conf"
    try:
        with initialize_config_dir(config_dir=str(conf), version_base="1.3"):
            cfg = compose("config", overrides=args.overrides)
        m = run_baseline(cfg, args.policy)
    except (ConfigError, ValueError, KeyError) as e:
        print(f"error: {str(e).splitlines()[0] if str(e) else type(e).__name__}", file=sys.stderr)
        return 2
    extra = (f"demo_progress={m['test_demo_progress']:.3f} contact_rate={m['test_contact_rate']:.3f}"
             if "test_demo_progress" in m else f"max_lift={m['test_max_lift']:.3f} (edit policy's baseline)")
    print(f"[baseline] {m['exp']}/{m['env']}/seed_{m['seed']} sigma={m['eval_sigma']}: success={m['test_success_rate']:.3f} "
          + extra)
    return 0


if __name__ == "__main__":
    sys.exit(main())
