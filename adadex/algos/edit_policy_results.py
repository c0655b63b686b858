"""Tools on a finished edit-policy result: its final tests re-run with its exported rule in the current env
(`retest`), and the rule rebuilt from the run's checkpoint for a result made before rules were exported (`export`).

    python -m adadex.algos.edit_policy_results retest RESULT_DIR... --why TEXT [--episodes N]
    python -m adadex.algos.edit_policy_results export RESULT_DIR [--checkpoint PATH]
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import torch
from omegaconf import OmegaConf
from torchrl.data import Bounded

from adadex.algos.edit_policy import (
    CKPT_NAME,
    OBS_DIM,
    EditDecisionEnv,
    edit_box,
    edit_rule_of,
    evaluate_policy,
    policy_conf,
    wide_spec,
)
from adadex.rl.checkpoint import load_checkpoint
from adadex.run_config import env_spec, hold_steps


def retest(result_dir: str | Path, why: str, episodes: int | None = None) -> dict:
    """Re-run a finished edit-policy result's final test (and its wider-range test) with its exported rule
    (edit_rule.npz) in the env of the current code, on the same seeds; rewrite metrics.json's test fields and
    keep the values before under "retest" (commit, why, previous, original, earlier)."""
    import json

    from adadex.algos.edit_search import final_test_seed, replay_lead_of, search_env
    from adadex.io import read_yaml, write_json_atomic
    from adadex.provenance import git_commit
    from adadex.results import retest_history
    from adadex.retarget.edit import EDIT_RULE_NAME, EditRule

    result_dir = Path(result_dir)
    path = result_dir / "metrics.json"
    m = json.loads(path.read_text())
    if m.get("algo") != "edit_policy":
        raise ValueError(f"{path}: not an edit-policy result")
    rule = EditRule.load(result_dir / EDIT_RULE_NAME)
    cfg = OmegaConf.create(read_yaml(result_dir / "config.yaml", ValueError, "run config"))
    # the result's own pose estimate (a result made before the estimate read the simulator's pose)
    conf = replace(policy_conf(cfg), pose_estimate_noise=list(m.get("test_pose_estimate_noise", [0.0, 0.0])))
    init, half = edit_box(conf)
    if not (np.allclose(init, rule.init) and np.allclose(half, rule.half)):
        raise ValueError(f"{result_dir}: its edit rule's box ({rule.half.tolist()}) is not its config's ({half.tolist()})")
    spec = env_spec(cfg)
    seed, horizon, sigma = int(m["seed"]), int(m["horizon"]), float(m["test_sigma"])
    lead = int(m.get("replay_lead", replay_lead_of(conf, int(cfg.env.control_freq))))
    n = int(episodes or m["test_episodes"])
    test_seed = final_test_seed(seed, m.get("test_pose_split", "development"))
    hold = hold_steps(m.get("test_hold_s", 0.0), int(cfg.env.control_freq))  # the result's own protocol
    new: dict[str, Any] = {}
    specs = [("test", spec, None)]
    if m.get("test_wide_scale"):
        specs.append(("test_wide", wide_spec(spec, float(m["test_wide_scale"])), (rule.p_max, rule.yaw_max)))
    for prefix, sp, feature_range in specs:
        sim = search_env(sp, seed)
        try:
            if sim.unwrapped.reference.content_hash() != rule.reference_hash:
                raise ValueError(f"{result_dir}: its rule was trained on reference {rule.reference_hash}, the env has "
                                 f"{sim.unwrapped.reference.content_hash()}")
            env = EditDecisionEnv(sim, sim.unwrapped.reference, conf, horizon, test_seed, lead, feature_range)
            t = evaluate_policy(env, rule, n, sigma, test_seed, full_horizon=True, hold_steps=hold)
            redraws = sim.unwrapped.start_redraws_total
        finally:
            sim.close()
        new.update({f"{prefix}_success_rate": t.success_rate, f"{prefix}_held_rate": t.held_rate, f"{prefix}_max_lift": t.max_lift,
                    f"{prefix}_episodes": t.episodes, f"{prefix}_start_redraws": int(redraws)})
        if prefix == "test":
            new.update(test_steps=t.steps, test_held_episodes=t.held_episodes, test_success_episodes=t.success_episodes)
    m["retest"] = {"commit": git_commit(), "why": why, "seed_base": test_seed,
                   **retest_history(m, [k for k in new if k in m])}
    m.update(new)
    write_json_atomic(path, m)
    return m


def export_rule(result_dir: str | Path, checkpoint: str | Path | None = None, runs_dir: str | Path | None = None) -> Path:
    """Write edit_rule.npz beside a finished edit-policy result (its metrics.json and config.yaml) from the run's
    checkpoint (edit_policy.pt; default: the run_dir its metrics.json names), for results made before runs wrote
    the rule themselves. The reference hash is the result's; the feature range and box are its config's."""
    import json

    from adadex.io import read_yaml
    from adadex.retarget.edit import EDIT_RULE_NAME
    from adadex.rl.policy import build_policy

    result_dir = Path(result_dir)
    m = json.loads((result_dir / "metrics.json").read_text())
    if m.get("algo") != "edit_policy":
        raise ValueError(f"{result_dir}: not an edit-policy result")
    cfg = OmegaConf.create(read_yaml(result_dir / "config.yaml", ValueError, "run config"))
    if checkpoint is None:  # run_dir as the run recorded it (adadex.provenance.portable_path)
        from adadex.provenance import resolve_portable

        checkpoint = resolve_portable(m["run_dir"], runs_dir) / CKPT_NAME
    ckpt = Path(checkpoint)
    st = load_checkpoint(ckpt)
    conf = policy_conf(cfg)
    init, half = edit_box(conf)
    actor, _, _ = build_policy(OBS_DIM, Bounded(-1.0, 1.0, (len(half),), dtype=torch.float32), list(conf.hidden),
                               list(conf.hidden), init_log_std=conf.init_log_std, norm_obs=False)
    actor.load_state_dict(st["actor"])
    p_max, yaw_max = float(cfg.curriculum.p_max), float(np.deg2rad(float(cfg.curriculum.theta_max_deg)))
    out = result_dir / EDIT_RULE_NAME
    edit_rule_of(actor, init, half, p_max, yaw_max, conf.ramp, m["reference_hash"], int(st["step"]),
                 st["first_success_step"]).save(out)
    return out




if __name__ == "__main__":
    import argparse
    import sys

    ap = argparse.ArgumentParser(prog="python -m adadex.algos.edit_policy_results", description="edit-policy utilities")
    sub = ap.add_subparsers(dest="cmd", required=True)
    e = sub.add_parser("export", help="write edit_rule.npz beside a finished result from its run's checkpoint")
    e.add_argument("result_dir")
    e.add_argument("--checkpoint", default=None, help="edit_policy.pt (default: the run_dir in its metrics.json)")
    e.add_argument("--runs-dir", default=None, help="the runs_dir its run_dir lies in, where that is outside the repo")
    r = sub.add_parser("retest", help="re-run a finished result's final tests with its edit_rule.npz (current env)")
    r.add_argument("result_dirs", nargs="+")
    r.add_argument("--why", required=True, help="the reason recorded in metrics.json's retest record")
    r.add_argument("--episodes", type=int, default=None, help="test episodes (default: the result's own count)")
    a = ap.parse_args()
    try:
        if a.cmd == "export":
            print(export_rule(a.result_dir, a.checkpoint, a.runs_dir))
        else:
            for d in a.result_dirs:
                out = retest(d, a.why, a.episodes)
                prev = out["retest"]["previous"]
                print(f"{d}: " + ", ".join(f"{k} {prev[k]} -> {out[k]}" for k in prev), flush=True)
    except (ValueError, OSError, KeyError) as err:
        print(f"error: {err}", file=sys.stderr)
        raise SystemExit(2) from None
