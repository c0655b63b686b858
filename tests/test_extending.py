"""docs/extending.md, done step by step in a temporary copy of conf/: a new preset, a new env (a reference of a
shipped object under its own name) and a new algorithm each run through adadex.train.train; a new reward
ablation (a preset on an existing key, and a new switch edited into a copy of adadex/) and a new object (its
source edits applied to a copy of adadex/, its demo, reference and a run by the page's own commands), with
the YAML, the edits and the commands read from the page."""

from __future__ import annotations

import json
import re
import shlex
import shutil
import subprocess
import sys
import time
from pathlib import Path

import pytest
import torch
import yaml
from hydra import compose, initialize_config_dir
from hydra.core.global_hydra import GlobalHydra

ROOT = Path(__file__).resolve().parents[1]
CONF = ROOT / "conf"
DOC = ROOT / "docs" / "extending.md"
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


def _doc_block(start: str) -> str:
    """The one fenced code block of docs/extending.md whose text starts with `start` (a list item's indent removed)."""
    found = []
    for m in re.finditer(r"^( *)```[a-z]*\n(.*?)^\1```", DOC.read_text(), flags=re.S | re.M):
        n = len(m.group(1))
        text = "".join(line[n:] if line.strip() else "\n" for line in m.group(2).splitlines(keepends=True))
        if text.startswith(start):
            found.append(text)
    assert len(found) == 1, f"docs/extending.md: {len(found)} code blocks start with {start!r}"
    return found[0]


def _apply_edit(root: Path, block: str) -> Path:
    """One of the page's source edits: `# <path>`, then lines marked ' ' (kept), '-' (removed), '+' (added)."""
    head, *lines = block.rstrip("\n").split("\n")
    path = root / head.removeprefix("# ")
    old = "".join(line[1:] + "\n" for line in lines if line[:1] in (" ", "-"))
    new = "".join(line[1:] + "\n" for line in lines if line[:1] in (" ", "+"))
    text = "\n" + path.read_text()
    assert text.count("\n" + old) == 1, f"{head}: the lines this edit replaces are not in {path} (once)"
    path.write_text(text.replace("\n" + old, "\n" + new, 1)[1:])
    return path


def _commands(block: str) -> list[list[str]]:
    """The page's shell lines as argv lists, `python` = this interpreter."""
    out = []
    for line in block.splitlines():
        argv = shlex.split(line, comments=True)
        if argv:
            assert argv[0] == "python", line
            out.append([sys.executable, *argv[1:]])
    return out


def _run(argv: list[str], cwd: Path) -> subprocess.CompletedProcess:
    r = subprocess.run(argv, cwd=cwd, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, f"{' '.join(argv[1:])} exited {r.returncode}:\n{r.stdout[-2000:]}\n{r.stderr[-3000:]}"
    return r


def _tree(root: Path, package: bool) -> None:
    """run.py (and, with `package`, adadex/) beside the conf/ copy in `root`: a working tree whose run.py reads
    that conf/ and, with `package`, imports that adadex/ (the script's or the current folder comes first)."""
    shutil.copy(ROOT / "run.py", root / "run.py")
    if package:
        shutil.copytree(ROOT / "adadex", root / "adadex", ignore=shutil.ignore_patterns("__pycache__"))


def _reward_terms(cfg, lift: float) -> dict[str, float]:
    """GraspReward of a composed config on one made-up state: fingertips at the reference's first frame,
    thumb and all fingers touching, the object `lift` m up."""
    from adadex.retarget import load_reference
    from adadex.rewards import GraspReward
    from adadex.run_config import reward_config

    ref = load_reference(str(cfg.env.task))
    r = GraspReward(reward_config(cfg), ref, 1, "cpu", int(cfg.env.horizon))
    total, terms = r.compute({"tip_rel_obj": torch.as_tensor(ref.fingertip_rel_obj[:1], dtype=torch.float32),
                              "contacts": torch.ones(1, 5, dtype=torch.bool), "obj_lift": torch.tensor([lift])})
    return {"total": float(total[0]), **{k: float(terms[k][0]) for k in ("traj", "contact", "height")}}


def test_a_new_preset(conf_copy, tmp_path):
    from adadex.run_config import validate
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
    import adadex.algos as A
    import adadex.run_config as C
    import adadex.train as T
    from adadex.algos.ppo import build_env_factory
    from adadex.rl.baselines import ConstantActionPolicy
    from adadex.rl.evaluate import evaluate, protocol_seed

    monkeypatch.setattr(A, "ALGORITHMS", dict(A.algorithms()))  # this test's registration goes with it

    @A.register("zero_action")  # step 1: the module's runner registers itself
    def zero_action(job: A.Job) -> A.Outcome:
        """An 'algorithm' that learns nothing: the zero-action policy, tested by the protocol."""
        t0 = time.time()
        env = build_env_factory(job.cfg)()
        try:
            test = evaluate(env, ConstantActionPolicy(env.action_spec), C.eval_episode_count(job.cfg),
                            float(job.cfg.eval.sigma), seed=protocol_seed(int(job.cfg.seed)))
        finally:
            env.close()
        return A.Outcome({"status": "ok", "total_steps": 0, **test, "wall_clock_s": time.time() - t0}, [], None, "zero")

    assert A.algorithm("zero_action") is zero_action
    (conf_copy / "algo" / "zero_action.yaml").write_text("name: zero_action\n")  # step 2
    (conf_copy / "exp" / "zero_action.yaml").write_text(
        "# @package _global_\ndefaults:\n  - override /algo: zero_action\n  - override /protocol: fixed\n\n"
        "exp_name: zero_action\n")
    m = T.train(compose("config", overrides=["+exp=zero_action", "env=mustard_pose1", *SMOKE, *_dirs(tmp_path)]))
    assert m["status"] == "ok" and m["exp"] == "zero_action" and m["total_steps"] == 0
    assert m["test_success_rate"] == 0.0 and m["test_episodes"] >= 1


def test_a_new_reward_ablation_on_an_existing_key(conf_copy, tmp_path):
    from adadex.analysis import tables
    from adadex.run_config import validate

    preset = _doc_block("# @package _global_\n# conf/exp/ablation_no_bonus.yaml:")
    (conf_copy / "exp" / "ablation_no_bonus.yaml").write_text(preset)
    cfg = compose("config", overrides=["+exp=ablation_no_bonus", "env=mustard_pose1"])
    validate(cfg)
    assert cfg.reward.success_bonus == 0.0 and cfg.curriculum.mode == "fixed" and cfg.eval.sigma == 0.0
    # grasped and 0.25 m up: height = R_c R_h = 2 x (50 x 0.20 [+ 20 bonus]); every other term as the full reward's
    full = _reward_terms(compose("config", overrides=["+exp=ablation_full", "env=mustard_pose1"]), 0.25)
    no_bonus = _reward_terms(cfg, 0.25)
    assert full["height"] == pytest.approx(60.0) and no_bonus["height"] == pytest.approx(20.0)
    assert no_bonus["traj"] == full["traj"] and no_bonus["contact"] == full["contact"] == pytest.approx(2.0)

    # the page's grid line, narrowed to one env and seed, in a tree whose run.py reads the conf/ copy
    _tree(tmp_path, package=False)
    lines = _commands(_doc_block("python run.py +exp=ablation_no_bonus"))
    (sweep,) = [c for c in lines if "+sweep=ablation_table" in c]
    _run([*sweep, "env=mustard_pose1", "seed=0", *SMOKE, *_dirs(tmp_path)], cwd=tmp_path)
    seed_dir = tmp_path / "results" / "ablation_table" / "ablation_no_bonus" / "mustard_pose1" / "seed_0"
    m = json.loads((seed_dir / "metrics.json").read_text())
    assert m["status"] == "ok" and m["exp"] == "ablation_no_bonus" and m["total_steps"] == 192
    assert yaml.safe_load((seed_dir / "config.yaml").read_text())["reward"]["success_bonus"] == 0.0

    # Table II: an extra row under its exp name, no paper row; summary.md: its cell
    assert tables.main(["--results", str(tmp_path / "results"), "--out", str(tmp_path / "tables"), "--quick",
                        "--all-runs"]) == 0
    table2 = (tmp_path / "tables" / "table2_ablation.md").read_text()
    assert "| ablation_no_bonus (this suite) |" in table2 and "ablation_no_bonus (paper)" not in table2
    summary = (tmp_path / "tables" / "summary.md").read_text()
    assert "| ablation_table | ablation_no_bonus | mustard_pose1 | smoke |" in summary


# _reward_terms in the edited copy (run in its folder: `python -c` imports the adadex/ there)
SWITCH_CHECK = """
import json, sys
import torch
from hydra import compose, initialize_config_dir
import adadex
from adadex.config import register_configs
from adadex.run_config import validate
from adadex.run_config import reward_config
from adadex.retarget import load_reference
from adadex.rewards import GraspReward
register_configs()
ref = load_reference("mustard_pose1")
info = {"tip_rel_obj": torch.as_tensor(ref.fingertip_rel_obj[:1], dtype=torch.float32),
        "contacts": torch.ones(1, 5, dtype=torch.bool), "obj_lift": torch.tensor([0.1])}
out = {"package": adadex.__file__}
with initialize_config_dir(config_dir=sys.argv[1], version_base="1.3"):
    for exp in ("ablation_full", "ablation_gate_only"):
        cfg = compose("config", overrides=[f"+exp={exp}", "env=mustard_pose1"])
        validate(cfg)
        total, terms = GraspReward(reward_config(cfg), ref, 1, "cpu", int(cfg.env.horizon)).compute(info)
        out[exp] = {"total": float(total[0]), **{k: float(terms[k][0]) for k in ("traj", "contact", "height")}}
print(json.dumps(out))
"""


def test_a_new_reward_switch(conf_copy, tmp_path):
    preset = _doc_block("# @package _global_\n# conf/exp/ablation_gate_only.yaml:")
    (conf_copy / "exp" / "ablation_gate_only.yaml").write_text(preset)
    with pytest.raises(Exception, match="use_contact_alone"):  # without the field: an unknown key
        compose("config", overrides=["+exp=ablation_gate_only", "env=mustard_pose1"])
    _tree(tmp_path, package=True)
    for path in ("adadex/rewards/config.py", "adadex/rewards/compose.py"):
        _apply_edit(tmp_path, _doc_block(f"# {path}\n"))
    r = _run([sys.executable, "-c", SWITCH_CHECK, str(conf_copy)], cwd=tmp_path)
    out = json.loads(r.stdout.strip().splitlines()[-1])
    assert Path(out["package"]).parent == tmp_path / "adadex"  # the edited copy, not the repository's package
    full, gate = out["ablation_full"], out["ablation_gate_only"]
    # grasped, 0.1 m up: full = R_t + R_c (1 + R_h), R_c = 2, R_h = 5; without the standalone R_c: R_t + R_c R_h
    assert full["contact"] == pytest.approx(2.0) and gate["contact"] == 0.0
    assert gate["height"] == full["height"] == pytest.approx(10.0) and gate["traj"] == full["traj"]
    assert gate["total"] == pytest.approx(full["total"] - 2.0)


OBJECT_EDITS = ("adadex/objects.py", "adadex/envs/registry.py", "adadex/demos/synthetic.py", "adadex/demos/__init__.py")


@pytest.mark.slow  # three subprocesses (demo, reference, a smoke run): ~30 s on a loaded 2-core machine
def test_a_new_object(conf_copy, tmp_path, monkeypatch):
    from adadex.analysis import tables
    from adadex.demos import HumanDemo
    from adadex.demos.validation import check_grasp
    from adadex.objects import OBJECTS, ObjectSpec
    from adadex.retarget.reference import RobotReference

    _tree(tmp_path, package=True)
    edits = {path: _doc_block(f"# {path}\n") for path in OBJECT_EDITS}
    for block in edits.values():
        _apply_edit(tmp_path, block)
    for argv in _commands(_doc_block("python -m adadex.demos generate block_pose1")):
        _run([*argv, *SMOKE, *_dirs(tmp_path)] if argv[1] == "run.py" else argv, cwd=tmp_path)

    data = tmp_path / "adadex" / "data"
    (line,) = [x[1:] for x in edits["adadex/objects.py"].splitlines() if x.startswith("+")]
    assert "block" not in OBJECTS  # the edits went to the copy only
    monkeypatch.setitem(OBJECTS, "block", eval("{" + line + "}", {"ObjectSpec": ObjectSpec})["block"])
    grasp = check_grasp(HumanDemo.load(data / "demos" / "block_pose1.npz"))
    assert grasp.valid and "thumb" in grasp.touching, grasp.problems
    ref = RobotReference.load(data / "references" / "block_pose1.npz")
    assert ref.object_id == "block"
    seed_dir = tmp_path / "results" / "main_table" / "ours" / "block_pose1" / "seed_0"
    m = json.loads((seed_dir / "metrics.json").read_text())
    assert m["status"] == "ok" and m["env"] == "block_pose1" and m["reference_hash"] == ref.content_hash()

    # summary.md lists the cell; Table I keeps the paper's eight columns (the tables read no task list)
    assert tables.main(["--results", str(tmp_path / "results"), "--out", str(tmp_path / "tables"), "--quick",
                        "--all-runs"]) == 0
    assert "| main_table | ours | block_pose1 | smoke |" in (tmp_path / "tables" / "summary.md").read_text()
    table1 = (tmp_path / "tables" / "table1_main.md").read_text()
    assert "| Ours (this suite) |" in table1 and "block" not in table1
