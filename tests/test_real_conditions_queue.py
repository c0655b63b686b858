"""scripts/real_conditions_queue.sh: which cells each queue runs, and that it refuses a tree with uncommitted code."""

from __future__ import annotations

import os
import subprocess
from pathlib import Path

SCRIPT = Path(__file__).resolve().parents[1] / "scripts" / "real_conditions_queue.sh"


def _queue(q, tree: Path, **env) -> subprocess.CompletedProcess:
    return subprocess.run(["bash", str(SCRIPT), str(q), str(tree)], capture_output=True, text=True,
                          env={**os.environ, "DRY": "1", **env})


def test_the_two_queues_split_the_cells_and_skip_done_ones(tmp_path):
    subprocess.run(["git", "init", "-q", str(tmp_path)], check=True)
    (tmp_path / "f").write_text("x")
    subprocess.run(["git", "-C", str(tmp_path), "add", "f"], check=True)
    subprocess.run(["git", "-C", str(tmp_path), "-c", "user.name=t", "-c", "user.email=t@t", "commit", "-qm", "x"],
                   check=True)
    done = tmp_path / "results/real_conditions/edit_policy_yaw/mustard_pose1/seed_0"
    done.mkdir(parents=True)
    (done / "metrics.json").write_text("{}")
    q0, q1 = (_queue(q, tmp_path).stdout.splitlines() for q in (0, 1))
    assert q0[:2] == ["bleach_pose1 seed 0", "cracker_pose1 seed 0"] and q1[0] == "mustard_pose2 seed 0"
    assert "mustard_pose1 seed 0" not in q0 + q1  # done: skipped
    # a tree without sugar_pose2's grasp scored over the range (and its v4) runs none of its cells, and says so
    assert not any(c.startswith("sugar_pose2") for c in q0 + q1) and "sugar_pose2 skipped" in _queue(0, tmp_path).stderr
    assert len(q0) + len(q1) == 40 - 5 - 1 and not set(q0) & set(q1)
    # QUEUE=all runs both queues' cells in order; ENVS picks envs
    assert sorted(_queue("all", tmp_path).stdout.splitlines()) == sorted(q0 + q1)
    assert _queue("all", tmp_path, ENVS="cracker_pose2 bleach_pose1").stdout.splitlines()[:3] == [
        "bleach_pose1 seed 0", "cracker_pose2 seed 0", "bleach_pose1 seed 1"]
    r = _queue(2, tmp_path)
    assert r.returncode == 2 and "QUEUE must be 0, 1 or all" in r.stderr and r.stderr.count("\n") == 1
    (tmp_path / "f").write_text("changed")
    r = _queue(0, tmp_path)
    assert r.returncode == 2 and "uncommitted changes" in r.stderr and r.stderr.count("\n") == 1
