"""tests/warm_python.run_python gives what subprocess.run gives, and falls back to it where a preloaded fork would not
be a fresh interpreter."""

from __future__ import annotations

import subprocess
import sys

from warm_python import ROOT, _forkable, run_python


def test_same_exit_code_and_output_as_a_fresh_interpreter():
    for args in (["-m", "adadex.rl.baselines", "--policy", "nosuch"], ["-m", "adadex.rl.baselines", "--help"]):
        cmd = [sys.executable, *args]
        fresh = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=120)
        warm = run_python(cmd, cwd=ROOT, timeout=120)
        assert (warm.returncode, warm.stdout, warm.stderr) == (fresh.returncode, fresh.stdout, fresh.stderr)
        assert warm.args == cmd
    assert fresh.returncode == 0 and "--policy" in fresh.stdout


def test_only_this_checkouts_own_clis_are_forked(tmp_path):
    assert _forkable(["run.py", "+exp=ours"], ROOT) and _forkable([str(ROOT / "run.py")], ROOT)
    assert _forkable(["-m", "adadex.skills", "select"], ROOT)
    assert not _forkable(["run.py"], tmp_path)  # a copied tree imports its own code
    assert not _forkable(["-m", "json.tool"], ROOT) and not _forkable(["-c", "print(1)"], ROOT)
    assert not _forkable(["-X", "importtime", "run.py"], ROOT)
    assert not _forkable(["run.py", "-m", "hydra/launcher=joblib", "seed=0,1"], ROOT)
    out = run_python([sys.executable, "-c", "import os; print(os.getcwd())"], cwd=tmp_path)
    assert out.returncode == 0 and out.stdout.strip() == str(tmp_path)
