"""Provenance (issue 15.6, DESIGN.md section 7): dirty-tree refusal, env.reference, reference hashes."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from hydra import compose, initialize_config_dir
from hydra.core.global_hydra import GlobalHydra

from adadex import provenance
from adadex.config import ConfigError, register_configs
from adadex.run_config import reference_source, validate
from adadex.run_identity import config_hash

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def compose_cfg():
    register_configs()
    GlobalHydra.instance().clear()
    with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base="1.3"):
        yield lambda *o: compose(config_name="config", overrides=list(o))
    GlobalHydra.instance().clear()


def test_dirty_tree_refused_only_where_results_could_be_committed(tmp_path):
    dirty, clean = "0" * 40 + "-dirty", "0" * 40
    msg = provenance.dirty_tree_refusal(ROOT / "results", False, dirty)
    assert msg and "allow_dirty=true" in msg and "\n" not in msg
    assert provenance.dirty_tree_refusal(ROOT / "results" / "new_sweep", False, dirty)
    assert provenance.dirty_tree_refusal(ROOT / "results", True, dirty) is None  # explicitly allowed
    assert provenance.dirty_tree_refusal(ROOT / "results", False, clean) is None
    assert provenance.dirty_tree_refusal(ROOT / "outputs" / "make_run", False, dirty) is None  # git-ignored
    assert provenance.dirty_tree_refusal(tmp_path, False, dirty) is None  # outside the repository


def test_make_run_writes_only_ignored_output():
    make = (ROOT / "Makefile").read_text()
    recipe = make.split("\nrun:", 1)[1].split("\n\n", 1)[0]
    assert "results/make_run" not in recipe and "paper_tables/generated/make_run" not in recipe
    assert not provenance._inside_repo_and_tracked_place(ROOT / "outputs" / "make_run" / "results")


def test_check_dirty_in_preflight(compose_cfg, monkeypatch):
    from adadex import preflight

    cfg = compose_cfg("+exp=ours", f"results_dir={ROOT / 'results'}")
    monkeypatch.setattr(provenance, "git_commit", lambda: "f" * 40 + "-dirty")
    with pytest.raises(ConfigError, match="uncommitted changes"):
        preflight.check_dirty(cfg)
    preflight.check_dirty(compose_cfg("+exp=ours", f"results_dir={ROOT / 'results'}", "allow_dirty=true"))
    assert config_hash(cfg) == config_hash(compose_cfg("+exp=ours", f"results_dir={ROOT / 'results'}", "allow_dirty=true"))


def test_env_reference_key(compose_cfg):
    assert reference_source(compose_cfg("env=mustard_pose1")) is None
    v1 = reference_source(compose_cfg("env=mustard_pose1", "env.reference=v1"))
    assert v1.endswith("references_v1/mustard_pose1.npz") and Path(v1).is_file()
    cfg = compose_cfg("env=mustard_pose1", "env.reference=/no/such/ref.npz")
    with pytest.raises(ConfigError, match="no reference file"):
        validate(cfg)
    # a different reference is a different config (its own run dir and hash)
    assert config_hash(compose_cfg("env=mustard_pose1")) != config_hash(compose_cfg("env=mustard_pose1", "env.reference=v1"))


def test_v1_reference_files_match_their_recorded_hashes():
    from adadex.algos.edit_search import retest_reference, v1_reference_hash
    from adadex.retarget.reference import RobotReference

    data = json.loads((ROOT / "adadex" / "data" / "reference_versions_v1.json").read_text())
    for task in ("mustard_pose1", "sugar_pose1", "cracker_pose2"):
        ref = RobotReference.load(ROOT / "adadex" / "data" / "references_v1" / f"{task}.npz")
        assert ref.content_hash() == data["references"][task] == v1_reference_hash(task)
    # a result without reference_hash was made before References v2: version 1
    path, h = retest_reference({"env": "mustard_pose1"}, None)
    assert path.endswith("references_v1/mustard_pose1.npz") and h == data["references"]["mustard_pose1"]
    with pytest.raises(ValueError, match="was made with"):  # a re-test never switches versions
        retest_reference({"env": "mustard_pose1"}, "shipped")


def test_reference_version_labels(tmp_path):
    from adadex.analysis import reference_labels

    data = json.loads((ROOT / "adadex" / "data" / "reference_versions_v1.json").read_text())
    assert reference_labels.reference_label(data["references"]["sugar_pose2"]) == "v1"
    assert reference_labels.reference_label(None, "sugar_pose2") == "v1"  # no hash: made before References v2
    assert reference_labels.reference_label("0123456789abcdef", "sugar_pose2").startswith("0123456789ab")
    # a shipped reference since replaced keeps its label (and is not the current one)
    replaced = json.loads((ROOT / "adadex" / "data" / "reference_versions_replaced.json").read_text())["references"]
    for task, labels in replaced.items():
        for h, label in labels.items():
            assert reference_labels.reference_label(h, task, 3) == label
            assert h not in reference_labels.shipped_labels(task), f"{task} {h} is still shipped"
        assert reference_labels.current_reference_label(task) not in labels.values()


def test_output_folders_do_not_make_the_tree_dirty(tmp_path):
    """A re-test rewrites tracked files under results/; that must not label the next re-test -dirty."""
    import shutil
    import subprocess

    repo = tmp_path / "repo"
    (repo / "results").mkdir(parents=True)
    (repo / "code.py").write_text("x = 1\n")
    (repo / "results" / "metrics.json").write_text("{}\n")
    git = ["git", "-c", "user.email=t@t", "-c", "user.name=t"]
    subprocess.run([*git, "init", "-q"], cwd=repo, check=True)
    subprocess.run([*git, "add", "."], cwd=repo, check=True)
    subprocess.run([*git, "commit", "-q", "-m", "x"], cwd=repo, check=True)
    old = provenance.REPO_ROOT
    try:
        provenance.REPO_ROOT = repo
        assert not provenance.git_commit().endswith("-dirty")
        (repo / "results" / "metrics.json").write_text('{"retest": 1}\n')
        assert not provenance.git_commit().endswith("-dirty")
        (repo / "code.py").write_text("x = 2\n")
        assert provenance.git_commit().endswith("-dirty")
    finally:
        provenance.REPO_ROOT = old
    shutil.rmtree(repo)


def test_paths_are_recorded_portably(tmp_path):
    """portable_path: repo-relative inside the repo, <runs_dir>/... in a runs_dir elsewhere, and back again."""
    from adadex.provenance import REPO_ROOT, RUNS_DIR_TOKEN, portable_path, resolve_portable

    inside = REPO_ROOT / "runs" / "single" / "x"
    assert portable_path(inside, tmp_path) == "runs/single/x" and resolve_portable("runs/single/x") == inside
    far = tmp_path / "runs" / "sweep" / "ours" / "seed_0"
    rec = portable_path(far, tmp_path / "runs")
    assert rec == f"{RUNS_DIR_TOKEN}/sweep/ours/seed_0" and resolve_portable(rec, tmp_path / "runs") == far
    assert portable_path(far) == str(far) and portable_path(far, tmp_path / "elsewhere") == str(far)
    with pytest.raises(ValueError, match="--runs-dir"):
        resolve_portable(rec)


def test_committed_results_record_no_path_of_the_machine_that_made_them():
    """No run_dir or checkpoint in a committed result's JSON is an absolute path (scripts/portable_paths.py)."""
    from adadex.provenance import REPO_ROOT

    bad = []
    for f in sorted((REPO_ROOT / "results").rglob("*.json")):
        try:
            data = json.loads(f.read_text())
        except ValueError:
            continue
        if isinstance(data, dict):
            bad += [f"{f.relative_to(REPO_ROOT)}: {k} {data[k]}" for k in ("run_dir", "checkpoint")
                    if isinstance(data.get(k), str) and data[k].startswith("/")]
    assert not bad, "absolute paths (run scripts/portable_paths.py --runs-dir <dir> on them):\n" + "\n".join(bad[:20])
