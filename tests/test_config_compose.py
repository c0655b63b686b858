"""Compose every +exp preset and every sweep; bad configs fail with one line (exit 2)."""

from __future__ import annotations

import itertools
import re
import subprocess
import sys
from pathlib import Path

import pytest
from hydra import compose
from omegaconf import OmegaConf
from warm_python import run_python

from adadex.config import ConfigError
from adadex.run_config import validate
from adadex.run_identity import config_hash

ROOT = Path(__file__).resolve().parents[1]
CONF = ROOT / "conf"
EXPS = sorted(p.stem for p in (CONF / "exp").glob("*.yaml"))
SWEEPS = sorted(p.stem for p in (CONF / "sweep").glob("*.yaml"))
ENV_FILES = sorted(p.stem for p in (CONF / "env").glob("*.yaml"))


def test_groups_present():
    assert {"ours", "vividex", "vividex_curriculum", "direct", "ablation_no_traj", "ablation_no_contact",
            "ablation_no_height"} <= set(EXPS)
    from adadex.curriculum import ZETA_GRID

    assert {f"zeta_{z}" for z in ZETA_GRID} <= set(EXPS)
    assert {"main_table", "ablation_table", "curriculum_figure", "skills"} <= set(SWEEPS)
    from adadex.envs import TASKS

    assert ENV_FILES == ["pickcube", "pushcube"]  # built-in ManiSkill tasks (dev, the PPO peer check); the AdaDex tasks' env options come from the registry (register_configs)
    assert not set(TASKS) & set(ENV_FILES)
    assert {p.stem for p in (CONF / "budget").glob("*.yaml")} >= {"paper", "cpu", "demo", "smoke"}


def test_every_task_is_an_env_option(hydra_ctx):
    from adadex.envs import TASKS

    for task in TASKS:
        cfg = compose("config", overrides=[f"env={task}"])
        assert (cfg.env.name, cfg.env.task, cfg.env.maniskill_id, cfg.env.horizon) == (task, task, None, 80)
        validate(cfg)


@pytest.mark.parametrize("exp", EXPS)
def test_compose_exp(hydra_ctx, exp):
    cfg = compose("config", overrides=[f"+exp={exp}"])
    assert cfg.exp_name == exp
    validate(cfg)
    if exp.startswith("ablation") or exp in ("demo_edit", "demo_edit_best"):
        assert cfg.curriculum.mode == "fixed" and cfg.eval.sigma == 0.0
    else:
        assert cfg.eval.sigma == 1.0
    assert cfg.algo.name == ("edit_search" if exp.startswith("demo_edit") else
                             "edit_policy" if exp in ("edit_policy", "edit_policy_yaw") else "ppo")
    if exp.startswith("vividex"):
        assert cfg.reward.kind == "mapping"
    if exp.startswith("zeta_"):
        assert cfg.curriculum.zeta == float(exp.split("_")[1]) and cfg.curriculum.mode == "curriculum"


def test_paper_budget(hydra_ctx):
    cfg = compose("config", overrides=["+exp=ours", "budget=paper"])
    assert cfg.budget.total_steps == 200_000_000 and cfg.curriculum.fixed_fraction == 0.4


def _expand(value: str) -> list[str]:
    value = str(value)
    if value.startswith("range("):
        return [str(i) for i in range(*map(int, value[6:-1].split(",")))]
    return value.split(",")


@pytest.mark.parametrize("sweep", SWEEPS)
def test_compose_sweep(hydra_ctx, sweep):
    cfg = compose("config", overrides=[f"+sweep={sweep}"], return_hydra_config=True)
    params = OmegaConf.to_container(cfg.hydra.sweeper.params)
    # several grids fill one results sweep: results/beyond/ (the edit search's and the edit policy's), results/skills/
    assert cfg.sweep_name == {"beyond_envs": "beyond", "edit_policy": "beyond", "edit_policy_yaw": "beyond",
                              "skills_edit_policy": "skills"}.get(sweep, sweep)
    grid = {k: _expand(v) for k, v in params.items()}
    expected = {"main_table": 120, "ablation_table": 160, "curriculum_figure": 60, "skills": 15, "beyond": 12,
                "beyond_envs": 6, "cpu_repro_budget": 3, "learning_check_v6": 9, "edit_policy": 24, "edit_policy_yaw": 24,
                "skills_edit_policy": 3, "real_conditions": 40}[sweep]
    assert len(list(itertools.product(*grid.values()))) == expected
    # every (exp, env) cell composes and validates (seeds do not change composition)
    for exp, env in itertools.product(grid["+exp"], grid["env"]):
        job = compose("config", overrides=[f"+sweep={sweep}", f"+exp={exp}", f"env={env}", "seed=1"])
        validate(job)
        assert job.sweep_name == cfg.sweep_name and job.exp_name == exp and job.env.name == env
    if sweep == "ablation_table":
        assert all(e.startswith("ablation") for e in grid["+exp"])
    if sweep == "cpu_repro_budget":  # issue 17's probe: ours at the fixed pose, tested at every checkpoint
        assert (job.curriculum.mode, job.budget.total_steps, job.eval.sigma, job.eval.at_checkpoints) == ("fixed", 1_000_000, 0.0, True)
    if sweep == "learning_check_v6":  # issue 29 item 7: ours from scratch at the fixed pose, <= 2M steps, the peer update
        assert (job.curriculum.mode, job.budget.total_steps, job.budget.rollout_steps, job.eval.sigma,
                job.eval.at_checkpoints, job.algo.gamma, job.algo.warmstart_episodes) == ("fixed", 2_000_000, 3200, 0.0,
                                                                                         True, 0.8, 0)


def test_validate_ranges(hydra_ctx):
    for bad in (["curriculum.zeta=1.0"], ["curriculum.zeta=0"], ["eval.sigma=2"], ["algo.gamma=1.5"],
                ["budget.total_steps=0"], ["resume=maybe"], ["curriculum.mode=sometimes"], ["env.task=nope"],
                ["+exp=demo_edit", "search.elites=99"], ["+exp=demo_edit", "search.lower=[0,0]"],
                ["+exp=demo_edit_oc", "search.episodes_per_candidate=0"], ["+exp=demo_edit", "search.init_mean=[0]"],
                ["+exp=demo_edit", "search.select=best"]):
        cfg = compose("config", overrides=bad)
        with pytest.raises(ConfigError) as e:
            validate(cfg)
        assert "\n" not in str(e.value)
    from adadex.preflight import preflight  # an algorithm no module registered: refused before any job starts

    with pytest.raises(ConfigError, match="unknown algo.name 'sac'; known: "):
        preflight(compose("config", overrides=["algo.name=sac"]), paths=False)


def test_config_hash_ignores_paths(hydra_ctx):
    a = compose("config", overrides=["results_dir=/a", "runs_dir=/b"])
    b = compose("config", overrides=["results_dir=/c"])
    c = compose("config", overrides=["seed=3"])
    assert config_hash(a) == config_hash(b) != config_hash(c)


@pytest.mark.parametrize("override,needle", [
    ("nosuchkey=1", "nosuchkey"),
    ("algo.lr=abc", "algo.lr"),
    ("curriculum.zeta=1.5", "zeta"),
    ("+exp=nosuchexp", "nosuchexp"),
])
def test_cli_bad_config_one_line(tmp_path, override, needle):
    r = run_python([sys.executable, str(ROOT / "run.py"), override, "budget=smoke", f"results_dir={tmp_path}/r",
                    f"runs_dir={tmp_path}/runs", "logger=none"], cwd=ROOT, timeout=120)
    assert r.returncode == 2, r.stderr
    lines = [ln for ln in r.stderr.splitlines() if ln.strip() and "WARNING" not in ln and "UserWarning" not in ln
             and not ln.startswith("  warnings.warn")]
    assert len(lines) == 1, lines
    assert needle in lines[0] and "Traceback" not in r.stderr
    assert not (tmp_path / "r").exists()  # a rejected config writes no (failure) result


def test_trial_runs_default_to_git_ignored_outputs(hydra_ctx):
    """Issue 34: a single run or an undeclared sweep writes outputs/results (git-ignored), a declared table
    sweep results/, an explicit results_dir= wins."""

    from adadex.provenance import REPO_ROOT
    from adadex.run_identity import table_sweeps

    assert {"main_table", "ablation_table", "curriculum_figure", "beyond", "skills"} <= table_sweeps()
    assert compose("config", overrides=["+exp=ours"]).results_dir == "outputs/results"
    assert compose("config", overrides=["+exp=ours", "sweep_name=probe_x"]).results_dir == "outputs/results"
    assert compose("config", overrides=["+exp=ours", "sweep_name=main_table"]).results_dir == "results"
    assert compose("config", overrides=["+exp=ours", "results_dir=results/diagnosis"]).results_dir == "results/diagnosis"
    if (REPO_ROOT / ".git").exists():
        ignored = subprocess.run(["git", "check-ignore", "-q", "--no-index", "outputs/results/single/ours/e/seed_0/metrics.json"],
                                 cwd=REPO_ROOT)
        assert ignored.returncode == 0


@pytest.mark.parametrize("protocol, mode, sigma", [("fixed", "fixed", 0.0), ("curriculum", "curriculum", 1.0),
                                                   ("direct", "direct", 1.0)])
def test_a_protocol_is_the_curriculum_mode_with_its_test_range(hydra_ctx, protocol, mode, sigma):
    for ov in ([f"protocol={protocol}"], ["+exp=ours", f"protocol={protocol}"]):
        cfg = compose("config", overrides=ov)
        assert (cfg.curriculum.mode, cfg.eval.sigma) == (mode, sigma)


def _preset_base(exp: str) -> tuple[object, dict]:
    """What preset `exp` builds on (its parent preset and group choices, without its own body) and its body."""
    import yaml

    body = yaml.safe_load((CONF / "exp" / f"{exp}.yaml").read_text()) or {}
    overrides = []
    for d in body.pop("defaults", []):
        if isinstance(d, str):
            overrides.append(f"+exp={d}")
        else:
            ((k, v),) = d.items()
            overrides.append(f"{k.removeprefix('override /')}={v}")
    return compose("config", overrides=overrides), body


def _leaves(d: dict, prefix: str = ""):
    for k, v in d.items():
        if isinstance(v, dict) and v:
            yield from _leaves(v, f"{prefix}{k}.")
        else:
            yield f"{prefix}{k}", v


@pytest.mark.parametrize("exp", EXPS)
def test_a_preset_restates_nothing_that_is_its_default(hydra_ctx, exp):
    """Every key a preset sets differs from what it builds on (the defaults, its parent preset, its group
    choices): presets compose (protocol=fixed / curriculum / direct) instead of repeating a pair of keys."""
    base, body = _preset_base(exp)
    body.pop("exp_name")
    raw = OmegaConf.create(OmegaConf.to_container(base, resolve=False))  # compared as written: ${...} unresolved
    same = [k for k, v in _leaves(body) if OmegaConf.select(raw, k, default="<unset>") == v]
    assert not same, f"conf/exp/{exp}.yaml restates defaults: {same}"
    text = (CONF / "exp" / f"{exp}.yaml").read_text()
    assert "override /curriculum:" not in text or exp == "peer_ppo", "pick a protocol (fixed | curriculum | direct)"


@pytest.mark.parametrize("node, cls_name, kwargs, message", [
    ("env", "EnvConf", {"name": "x", "task": "x", "horizon": 0}, "env.horizon must be >= 1, got 0"),
    ("algo", "PPOConf", {"gamma": 1.5}, "algo.gamma must be in (0, 1], got 1.5"),
    ("sim", "SimConf", {"backend": "tpu"}, "sim.backend must be cpu or physx_cuda, got 'tpu'"),
    ("budget", "BudgetConf", {"name": "b", "total_steps": 0}, "budget.total_steps must be >= 1, got 0"),
    ("eval", "EvalConf", {"sigma": 2.0}, "eval.sigma must be in [0, 1], got 2.0"),
    ("search", "EditSearchConf", {"elites": 30}, "search.elites must be in [1, search.population], got 30 / 24"),
    ("edit_policy", "EditPolicyConf", {"epochs": 0}, "edit_policy.epochs must be >= 1, got 0"),
    ("search", "EditSearchConf", {"lift_floor": -0.01}, "search.lift_floor must be >= 0 (m), got -0.01"),
    ("edit_policy", "EditPolicyConf", {"lift_floor": -0.01}, "edit_policy.lift_floor must be >= 0 (m), got -0.01"),
])
def test_each_config_node_checks_itself(hydra_ctx, node, cls_name, kwargs, message):
    """The dataclass of a node refuses its own bad values, built directly or composed (validate only adds the
    checks that span nodes)."""
    import adadex.config as C

    cls = getattr(C, cls_name)
    cls(**{k: v for k, v in kwargs.items() if k in ("name", "task")})  # its defaults pass
    with pytest.raises(ConfigError) as e:
        cls(**kwargs)
    assert str(e.value) == message
    assert node in C.SELF_CHECKED
    overrides = [f"{node}.{k}={v}" for k, v in kwargs.items() if k not in ("name", "task")]
    with pytest.raises(ConfigError, match=re.escape(message)):
        validate(compose("config", overrides=["+exp=ours", *overrides]))
