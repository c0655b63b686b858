"""Shared fixtures."""

from __future__ import annotations

from pathlib import Path

import pytest
from hydra import initialize_config_dir
from hydra.core.global_hydra import GlobalHydra

CONF = Path(__file__).resolve().parents[1] / "conf"


@pytest.fixture(scope="module")
def hydra_ctx():
    """Hydra initialised on the project's conf/ for in-process compose() (one per test module)."""
    from adadex.config import register_configs

    register_configs()
    GlobalHydra.instance().clear()
    with initialize_config_dir(config_dir=str(CONF), version_base="1.3"):
        yield
    GlobalHydra.instance().clear()


# Shared test helpers live in helper modules (no tests in them) and reach the tests as these fixtures; no test
# module imports another.
@pytest.fixture(scope="session")
def results_tree():
    """tests/results_tree.py: write_run, realistic_tree, run_build, FIXTURE_CONFIG (analysis tests)."""
    import results_tree as mod

    return mod


@pytest.fixture(scope="session")
def skills_fakes():
    """tests/skills_fakes.py: FakeEnv, fake_factory, fake_reference, FakeVLMServer (skills / deploy tests)."""
    import skills_fakes as mod

    return mod


@pytest.fixture(scope="session")
def envs_common():
    """tests/envs_common.py: fk_reference, smooth_path (a synthetic reference from the sim's own kinematics)."""
    import envs_common as mod

    return mod
