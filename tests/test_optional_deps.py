"""Without Pinocchio and NLopt (a GPU image carrying only the simulation stack), the shipped tasks still
load their cached references and build; retargeting itself fails with one clear line."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

BLOCK = """
import sys
class _Block:
    def find_spec(self, name, path=None, target=None):
        if name.split(".")[0] in ("pinocchio", "nlopt"):
            raise ModuleNotFoundError(f"No module named {name!r}", name=name)
        return None
sys.meta_path.insert(0, _Block())
"""

PROBE = BLOCK + """
from adadex.retarget import load_reference
ref = load_reference("sugar_pose2")
print("reference", ref.num_frames)
from adadex.envs import make_env
env = make_env("sugar_pose2", num_envs=1, sim_backend="cpu")
env.reset(seed=0)
print("env ok")
from adadex.retarget.kinematics import robot_kinematics
try:
    robot_kinematics()
except ModuleNotFoundError as e:
    print("error:", e)
"""


def test_shipped_task_runs_without_pinocchio_and_nlopt():
    out = subprocess.run([sys.executable, "-c", PROBE], cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr[-2000:]
    lines = out.stdout.splitlines()
    assert any(line.startswith("reference") for line in lines)
    assert "env ok" in lines
    assert "error: pinocchio is not installed; it is needed for building robot references (retargeting) (pip install pin)" in lines


def test_missing_module_stand_in_names_the_package():
    import pytest

    from adadex.optional import MissingModule, optional_import

    stub = optional_import("adadex_no_such_module_xyz", "a test", "no-such-wheel")
    assert isinstance(stub, MissingModule) and not stub
    with pytest.raises(ModuleNotFoundError, match="adadex_no_such_module_xyz is not installed; it is needed for a test"):
        _ = stub.anything
    import numpy

    assert optional_import("numpy", "x") is numpy
