"""docs/extending.md, done step by step in a temporary copy of conf/: a new preset, a new env (a reference of a
shipped object under its own name) and a new algorithm each run through adadex.train.train."""

from __future__ import annotations

import shutil
import time
from pathlib import Path

import pytest
import torch
from hydra import compose, initialize_config_dir
from hydra.core.global_hydra import GlobalHydra

CONF = Path(__file__).resolve().parents[1] / "conf"
SMOKE = ["budget=smoke", "logger=none"]


@pytest.fixture
def conf_copy(tmp_path):
    """A copy of conf/ that a test may add files to, initialised for compose()."""
    from adadex.config import register_configs

    conf = tmp_path / "conf"
    shutil.copytree(CONF, conf)
    register_configs()
    GlobalHydra.instance().clear()
    n = torch.get_num_threads()
    with initialize_config_dir(config_dir=str(conf), version_base="1.3"):
        yield conf
    GlobalHydra.instance().clear()
    torch.set_num_threads(n)


def _dirs(tmp_path: Path) -> list[str]:
    return [f"results_dir={tmp_path}/results", f"runs_dir={tmp_path}/runs"]


def test_a_new_preset(conf_copy, tmp_path):
    from adadex.config import validate
    from adadex.train import train

    (conf_copy / "exp" / "ours_lowlr.yaml").write_text(
        "# @package _global_\ndefaults:\n  - ours\n\nexp_name: ours_lowlr\nalgo:\n  lr: 1.0e-4\n")
    cfg = compose("config", overrides=["+exp=ours_lowlr", "env=mustard_pose1", *SMOKE, *_dirs(tmp_path)])
    validate(cfg)
    assert cfg.algo.lr == 1.0e-4 and cfg.reward.kind == "following" and cfg.curriculum.mode == "curriculum"
    m = train(cfg)
    assert m["status"] == "ok" and m["exp"] == "ours_lowlr"
    assert (tmp_path / "results" / "single" / "ours_lowlr" / "mustard_pose1" / "seed_0" / "metrics.json").is_file()


def test_a_new_env_from_a_reference_of_a_shipped_object(conf_copy, tmp_path):
    from adadex.retarget import load_reference
    from adadex.train import train

    ref = load_reference("mustard_pose2")  # "my grasp": any mustard reference, here another pose's
    ref.save(tmp_path / "my_grasp.npz")
    cfg = compose("config", overrides=["+exp=ours", "env=mustard_pose1", f"env.reference={tmp_path}/my_grasp.npz",
                                       "env.name=mustard_my_grasp", *SMOKE, *_dirs(tmp_path)])
    m = train(cfg)
    assert m["status"] == "ok" and m["env"] == "mustard_my_grasp" and m["reference_hash"] == ref.content_hash()
    assert (tmp_path / "results" / "single" / "ours" / "mustard_my_grasp" / "seed_0" / "metrics.json").is_file()
    wrong = load_reference("sugar_pose1")
    wrong.save(tmp_path / "sugar.npz")
    bad = train(compose("config", overrides=["+exp=ours", "env=mustard_pose1", f"env.reference={tmp_path}/sugar.npz",
                                             "env.name=mustard_wrong", *SMOKE, *_dirs(tmp_path)]))
    assert bad["status"] == "failed" and "needs a mustard reference" in bad["error"] and "\n" not in bad["error"]


def test_a_new_algorithm(conf_copy, tmp_path, monkeypatch):
    import adadex.config as C
    import adadex.train as T
    from adadex.rl.baselines import ConstantActionPolicy
    from adadex.rl.evaluate import evaluate, protocol_seed

    def run_zero_action(job: T.Job) -> T.Outcome:
        """An 'algorithm' that learns nothing: the zero-action policy, tested by the protocol."""
        t0 = time.time()
        env = T.build_env_factory(job.cfg)()
        try:
            test = evaluate(env, ConstantActionPolicy(env.action_spec), C.eval_episode_count(job.cfg),
                            float(job.cfg.eval.sigma), seed=protocol_seed(int(job.cfg.seed)))
        finally:
            env.close()
        return T.Outcome({"status": "ok", "total_steps": 0, **test, "wall_clock_s": time.time() - t0}, [], None, "zero")

    monkeypatch.setattr(C, "ALGOS", (*C.ALGOS, "zero_action"))  # step 2
    monkeypatch.setitem(T.ALGORITHMS, "zero_action", run_zero_action)
    (conf_copy / "algo" / "zero_action.yaml").write_text("name: zero_action\n")  # step 3
    (conf_copy / "exp" / "zero_action.yaml").write_text(
        "# @package _global_\ndefaults:\n  - override /algo: zero_action\n  - override /curriculum: fixed\n\n"
        "exp_name: zero_action\neval:\n  sigma: 0.0\n")
    m = T.train(compose("config", overrides=["+exp=zero_action", "env=mustard_pose1", *SMOKE, *_dirs(tmp_path)]))
    assert m["status"] == "ok" and m["exp"] == "zero_action" and m["total_steps"] == 0
    assert m["test_success_rate"] == 0.0 and m["test_episodes"] >= 1
