"""adadex.train: the library entry point behind run.py (issue 16).

- train(cfg) on the smoke budget returns the metrics run.py writes (the same keys as metrics.json), with
  config.yaml beside it;
- the algorithm registry: one-line error for an unknown name, dispatch by algo.name;
- the step plan comes from the config; the curriculum given to PPOTrainer at construction is the one
  its training updates and checkpoints.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import torch
from hydra import compose

from adadex.config import ConfigError
from adadex.curriculum import Curriculum
from adadex.provenance import resolve_portable
from adadex.run_config import curriculum_config, step_plan

ROOT = Path(__file__).resolve().parents[1]
ENV = "sugar_pose2"
# the keys every run.py result has (tests/test_run_integration.py REQUIRED) and the PPO ones run.py adds
REQUIRED = ("exp", "env", "seed", "budget", "total_steps", "test_success_rate", "test_episodes", "wall_clock_s",
            "git_commit", "machine", "versions", "config_hash", "reference_hash", "status", "variant", "run_dir",
            "train_wall_s", "eval_wall_s", "frames_per_s", "env_frames_per_s", "final_sigma", "sigma_full_step",
            "iterations", "resumed_from", "num_envs", "sim_backend", "reward_kind", "curriculum_mode", "eval_sigma")


@pytest.fixture
def threads():
    n = torch.get_num_threads()  # train() sets one torch thread on the CPU learner, as run.py does
    yield
    torch.set_num_threads(n)


def _cfg(tmp_path: Path, *extra: str):
    return compose("config", overrides=["+exp=ours", f"env={ENV}", "budget=smoke", f"results_dir={tmp_path}/results",
                                        f"runs_dir={tmp_path}/runs", "logger=none", *extra])


def _result(tmp_path: Path, exp: str = "ours") -> Path:
    return tmp_path / "results" / "single" / exp / ENV / "seed_0"


def test_train_smoke_returns_the_metrics_run_py_writes(hydra_ctx, tmp_path, threads):
    from adadex.train import train

    cfg = _cfg(tmp_path)
    metrics = train(cfg)
    d = _result(tmp_path)
    written = json.loads((d / "metrics.json").read_text())
    assert set(metrics) == set(written)  # the same keys
    for k in REQUIRED:
        assert k in metrics, k
    assert metrics["status"] == "ok" and metrics["total_steps"] == 192 and metrics["test_episodes"] == 2
    assert metrics["iterations"] == step_plan(cfg).iterations == 6
    # without Hydra: cfg.run_dir (the keyed default), in the runs_dir outside the repo, so recorded as <runs_dir>/...
    assert metrics["run_dir"].startswith("<runs_dir>/")
    assert resolve_portable(metrics["run_dir"], cfg.runs_dir) == Path(cfg.run_dir)
    assert (d / "config.yaml").is_file() and (d / "curve.csv").is_file()
    assert (Path(cfg.run_dir) / "checkpoint.pt").is_file()
    seed_dir = Path(cfg.run_dir).parent
    assert (seed_dir / "latest").resolve() == Path(cfg.run_dir).resolve()  # the seed folder links this run


def test_train_bad_config_raises_and_records_nothing(hydra_ctx, tmp_path):
    from adadex.train import train

    with pytest.raises(ConfigError, match="budget.total_steps"):
        train(_cfg(tmp_path, "budget.total_steps=0"))
    assert not (tmp_path / "results").exists()
    # a multirun job records it instead (run.py passes record_config_errors there)
    m = train(_cfg(tmp_path, "budget.total_steps=0"), variant="v", record_config_errors=True)
    assert m["status"] == "failed" and m["error"].startswith("config error: budget.total_steps")
    assert json.loads((_result(tmp_path) / "v" / "metrics.json").read_text())["status"] == "failed"


def test_registry_unknown_algorithm_is_one_line(hydra_ctx, tmp_path):
    from adadex.algos import algorithm, algorithms

    ALGORITHMS = algorithms()
    options = {p.stem for p in (ROOT / "conf" / "algo").glob("*.yaml")}
    assert set(ALGORITHMS) == options  # every algo option has a runner, every runner an option
    with pytest.raises(ConfigError) as e:
        algorithm("sac")
    msg = str(e.value)
    assert "\n" not in msg and "'sac'" in msg and "ppo" in msg and "edit_search" in msg
    assert algorithm("ppo") is ALGORITHMS["ppo"]


def test_train_dispatches_through_the_registry(hydra_ctx, tmp_path, monkeypatch, threads):
    import adadex.algos as A
    import adadex.train as T

    seen = []

    def fake(job: A.Job) -> A.Outcome:
        seen.append(job)
        return A.Outcome({"status": "ok", "total_steps": job.plan.total_steps, "test_success_rate": 0.5,
                          "test_episodes": 1, "wall_clock_s": 0.0}, [{"step": job.plan.total_steps}], None, "fake")

    monkeypatch.setitem(A.algorithms(), "ppo", fake)
    m = T.train(_cfg(tmp_path))
    assert len(seen) == 1 and seen[0].plan == step_plan(seen[0].cfg) and seen[0].num_envs == 1
    assert m["status"] == "ok" and m["test_success_rate"] == 0.5 and m["total_steps"] == 192
    assert json.loads((_result(tmp_path) / "metrics.json").read_text())["test_success_rate"] == 0.5


def test_step_plan_from_config(hydra_ctx, tmp_path):
    cfg = _cfg(tmp_path, "budget.total_steps=100", "budget.rollout_steps=16", "sim.num_envs=2")
    p = step_plan(cfg)
    assert (p.num_envs, p.frames_per_batch, p.iterations, p.total_steps) == (2, 32, 4, 128)
    assert step_plan(cfg, 1).total_steps == 112  # 7 x 16


def test_curriculum_given_at_construction_is_the_one_used(hydra_ctx, tmp_path, threads):
    from adadex.algos.ppo import build_env_factory, build_trainer
    from adadex.rl.checkpoint import load_checkpoint
    from adadex.rl.ppo import PPOTrainer

    cfg = _cfg(tmp_path, "curriculum.fixed_fraction=0")
    plan = step_plan(cfg)
    env = build_env_factory(cfg)()
    try:
        cur = Curriculum(curriculum_config(cfg), plan.total_steps)
        calls: list[int] = []
        update = cur.update
        cur.update = lambda step, succ: (calls.append(step), update(step, succ))[1]
        tr = PPOTrainer(cfg, env, tmp_path / "run", curriculum=cur)
        assert tr.curriculum is cur
        tr.train(None)
        assert calls == list(range(plan.frames_per_batch, plan.total_steps + 1, plan.frames_per_batch))
        saved = load_checkpoint(tmp_path / "run" / "checkpoint.pt")["curriculum"]
        assert saved == cur.state_dict()

        with pytest.raises(ValueError, match="curriculum plans"):  # planned for other steps: refused
            PPOTrainer(cfg, env, tmp_path / "other", curriculum=Curriculum(curriculum_config(cfg), 10))
        built = build_trainer(cfg, env, tmp_path / "built")  # the run's builder: the plan's curriculum
        assert isinstance(built.curriculum, Curriculum) and built.curriculum.total_steps == plan.total_steps
        assert built.total_steps == plan.total_steps
        assert PPOTrainer(cfg, env, tmp_path / "none").curriculum is None  # the default: no curriculum
    finally:
        env.close()


def test_an_algorithm_registers_once(monkeypatch):
    """Two runners under one name are refused; a module run as a script (`python -m adadex.algos.<m>`) does not
    register its second copy."""
    import adadex.algos as A

    monkeypatch.setattr(A, "ALGORITHMS", dict(A.algorithms()))

    def other(job):  # pragma: no cover - never run
        raise AssertionError

    with pytest.raises(ValueError, match="'ppo' is registered twice"):
        A.register("ppo")(other)
    other.__module__ = "__main__"
    assert A.register("ppo")(other) is other and A.ALGORITHMS["ppo"] is not other
