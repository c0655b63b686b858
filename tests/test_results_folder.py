"""One result per config, written as one unit (issue 36 item 3).

- a run whose result folder holds a completed result of another config is refused (the first result is
  untouched); `overwrite=true` replaces it; the same config may rewrite its own result;
- a second run into a folder another run holds is refused while the first runs;
- the set is swapped in whole: a SIGKILL during the write leaves the old set (metrics + curve of one
  config), and the next claim removes the temp folders and files the kill left;
- every cut point of the two-rename swap is repaired to the old or the new set.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest
import torch
from hydra import compose

from adadex.results import (
    ResultFolderBusy,
    claim_result_dir,
    clean_leftovers,
    release_result_dir,
    result_conflict,
    write_results,
)

ENV = "sugar_pose2"


def _metrics(h: str, **extra) -> dict:
    return {"exp": "ours", "env": ENV, "seed": 0, "budget": "smoke", "total_steps": 1, "test_success_rate": 0.5,
            "test_episodes": 2, "wall_clock_s": 1.0, "git_commit": "x", "machine": {}, "versions": {},
            "config_hash": h, "reference_hash": None, "status": "ok", **extra}


def _write(d: Path, h: str, step: int) -> None:
    write_results(d, _metrics(h), [{"step": step, "success_rate": 0.5}], config=f"hash: {h}\n")


def _set(d: Path) -> tuple[str, str, str]:
    """(config hash in metrics, config.yaml, curve's first step): one config's set has one hash throughout."""
    m = json.loads((d / "metrics.json").read_text())
    return m["config_hash"], (d / "config.yaml").read_text().split()[-1], (d / "curve.csv").read_text().split()[1].split(",")[0]


def test_another_configs_result_is_refused_and_kept(tmp_path):
    d = tmp_path / "seed_0"
    _write(d, "aaaa", 1)
    with pytest.raises(ValueError, match="holds the result of another config.*config_hash aaaa, this run bbbb"):
        claim_result_dir(d, "config_hash", "bbbb")
    assert _set(d)[0] == "aaaa"
    assert not list(tmp_path.glob(".*.lock"))  # a refused claim leaves no lock file
    release_result_dir(claim_result_dir(d, "config_hash", "aaaa"))  # the same config may rewrite its own result
    release_result_dir(claim_result_dir(d, "config_hash", "bbbb", overwrite=True))
    assert result_conflict(d, "config_hash", "aaaa") is None
    (d / "metrics.json").write_text(json.dumps(_metrics("aaaa", status="failed")))
    assert result_conflict(d, "config_hash", "bbbb") is None  # a failed run holds no result


def test_a_held_folder_refuses_a_second_writer(tmp_path):
    d = tmp_path / "seed_0"
    first = claim_result_dir(d, "config_hash", "aaaa")
    try:
        with pytest.raises(ResultFolderBusy, match="being written by another run"):
            claim_result_dir(d, "config_hash", "aaaa")
    finally:
        release_result_dir(first)
    release_result_dir(claim_result_dir(d, "config_hash", "aaaa"))  # free again once released
    assert not list(tmp_path.glob(".*.lock"))


def test_variant_folders_survive_a_rewrite(tmp_path):
    d = tmp_path / "seed_0"
    _write(d, "aaaa", 1)
    _write(d / "algo.lr=0.001", "cccc", 7)
    (d / "episode_trace.csv").write_text("step\n1\n")  # part of the old set: not carried into the new one
    _write(d, "aaaa", 2)
    assert _set(d) == ("aaaa", "aaaa", "2")
    assert _set(d / "algo.lr=0.001")[0] == "cccc"
    assert not (d / "episode_trace.csv").exists()
    assert [p.name for p in tmp_path.iterdir()] == ["seed_0"]


@pytest.mark.parametrize("cut", ["before_swap", "between_renames", "after_swap"])
def test_every_cut_of_the_swap_is_repaired(tmp_path, cut):
    """Rebuild the folders as a kill at each point of _swap_in leaves them; clean_leftovers gives one whole set."""
    d = tmp_path / "seed_0"
    _write(d, "aaaa", 1)
    _write(d / "v=1", "vvvv", 5)
    new = tmp_path / ".seed_0.new-x1"
    _write(new, "bbbb", 2)  # complete: metrics.json is written last
    if cut == "before_swap":
        (new / "metrics.json").unlink()  # a partial staging folder
    else:
        old = tmp_path / ".seed_0.old-x2"
        os.replace(d, old)
        if cut == "after_swap":
            os.replace(new, d)
    clean_leftovers(d)
    expected = ("aaaa", "aaaa", "1") if cut == "before_swap" else ("bbbb", "bbbb", "2")
    assert _set(d) == expected
    assert _set(d / "v=1")[0] == "vvvv"  # the other variant's result is kept in every case
    assert [p.name for p in tmp_path.iterdir()] == ["seed_0"]


def test_atomic_temp_files_are_cleaned(tmp_path):
    d = tmp_path / "seed_0"
    _write(d, "aaaa", 1)
    (d / ".metrics.json.ab12cd34.json").write_text("{")
    (d / ".curve.csv.zz99yy88.csv").write_text("step")
    (d / "notes.txt").write_text("mine")
    removed = clean_leftovers(d)
    assert sorted(p.name for p in removed) == [".curve.csv.zz99yy88.csv", ".metrics.json.ab12cd34.json"]
    assert (d / "notes.txt").exists()


_SLOW_WRITER = """
import sys, time
from pathlib import Path
from adadex.results import write_results

class Slow:
    def save(self, path):
        Path(path).write_text("partial")
        print("saving", flush=True)
        time.sleep(60)

m = {"exp": "ours", "env": "e", "seed": 0, "budget": "b", "total_steps": 1, "test_success_rate": 0.5,
     "test_episodes": 2, "wall_clock_s": 1.0, "git_commit": "x", "machine": {}, "versions": {},
     "config_hash": "bbbb", "reference_hash": None, "status": "ok"}
write_results(Path(sys.argv[1]), m, [{"step": 2}], config="hash: bbbb\\n", artifacts={"edit.npz": Slow()})
"""


def test_sigkill_during_the_write_leaves_the_old_set_whole(tmp_path):
    d = tmp_path / "seed_0"
    _write(d, "aaaa", 1)
    p = subprocess.Popen([sys.executable, "-c", _SLOW_WRITER, str(d)], stdout=subprocess.PIPE, text=True)
    try:
        assert p.stdout.readline().strip() == "saving"  # the new config.yaml and curve are written by now
        os.kill(p.pid, signal.SIGKILL)
        p.wait(timeout=30)
    finally:
        if p.poll() is None:
            p.kill()
    assert _set(d) == ("aaaa", "aaaa", "1") and not (d / "edit.npz").exists()
    assert len(list(tmp_path.glob(".seed_0.new-*"))) == 1  # what the kill left ...
    release_result_dir(claim_result_dir(d, "config_hash", "aaaa"))
    assert [p.name for p in tmp_path.iterdir()] == ["seed_0"]  # ... the next claim removes


@pytest.fixture
def threads():
    n = torch.get_num_threads()
    yield
    torch.set_num_threads(n)


def test_train_refuses_another_configs_result(hydra_ctx, tmp_path, threads, monkeypatch):
    """The audit's case: the same run with algo.lr=1e-4 after one without it replaced the first result.
    (With tmp_path as the repository root, metrics.json also names its run_dir relative to it: issue 34.)"""
    from adadex import provenance
    from adadex.config import ConfigError
    from adadex.train import train

    monkeypatch.setattr(provenance, "REPO_ROOT", tmp_path)

    def cfg(*extra):
        return compose("config", overrides=["+exp=ours", f"env={ENV}", "budget=smoke", f"results_dir={tmp_path}/results",
                                            f"runs_dir={tmp_path}/runs", "logger=none", *extra])

    d = tmp_path / "results" / "single" / "ours" / ENV / "seed_0"
    first = train(cfg())
    assert first["run_dir"].startswith("runs/single/ours/") and not Path(first["run_dir"]).is_absolute()
    spec = torch.load(tmp_path / first["run_dir"] / "checkpoint.pt", weights_only=False)["policy_spec"]
    assert spec["reference_hash"] == first["reference_hash"] is not None  # issue 36: used only on its reference
    before = {p.name: p.read_bytes() for p in d.iterdir()}
    with pytest.raises(ConfigError, match=f"{d} holds the result of another config"):
        train(cfg("algo.lr=1e-4"))
    assert {p.name: p.read_bytes() for p in d.iterdir()} == before
    second = train(cfg("algo.lr=1e-4", "overwrite=true"))
    assert second["config_hash"] != first["config_hash"]
    assert json.loads((d / "metrics.json").read_text())["config_hash"] == second["config_hash"]
    assert not list(d.parent.glob(".*"))  # no lock or temp folder left beside the result


def test_a_run_prints_its_time_estimate_and_progress_lines(hydra_ctx, tmp_path, threads, capsys, monkeypatch):
    """Issue 34: a run names its budget in steps and, from this machine's last run of its kind, in minutes;
    each [progress] line (a log, not a terminal) gives the time left and the checkpoint's test."""
    import sys

    from adadex.train import PACE_FILE, train

    monkeypatch.setattr(sys.stderr, "isatty", lambda: False)

    def cfg(*extra):
        return compose("config", overrides=["+exp=ours", f"env={ENV}", "budget=smoke", f"results_dir={tmp_path}/results",
                                            f"runs_dir={tmp_path}/runs", "logger=none", "logger.progress_bar=true",
                                            "budget.checkpoint_every=64", "eval.at_checkpoints=true", *extra])

    train(cfg())
    out = capsys.readouterr().out
    assert "env steps, 6 batches of 32; time on this machine unknown until the first checkpoint" in out, out
    progress = [ln for ln in out.splitlines() if ln.startswith("[progress]")]
    assert len(progress) == 3 and "left~" in progress[0] and "test_success=" in progress[0], progress
    assert "left~" not in progress[-1]  # nothing left at the last checkpoint
    paces = json.loads((tmp_path / "runs" / PACE_FILE).read_text())
    assert list(paces) == ["ppo/sugar_pose2/1envs/32"] and paces["ppo/sugar_pose2/1envs/32"] > 0
    train(cfg("seed=1"))
    assert "; about 0 min on this machine (its last run of this kind: " in capsys.readouterr().out


def test_a_run_dir_in_use_refuses_a_second_run(tmp_path):
    """Two runs of one config (one keyed run dir) never write one checkpoint at once (adadex.io.exclusive_lock)."""
    from adadex.train import RunDirBusy, lock_run_dir

    first = lock_run_dir(tmp_path / "run")
    try:
        with pytest.raises(RunDirBusy, match="in use by another run of the same config"):
            lock_run_dir(tmp_path / "run")
    finally:
        first.close()
    lock_run_dir(tmp_path / "run").close()  # free once the first is done
