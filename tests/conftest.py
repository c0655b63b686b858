"""Shared fixtures."""

from __future__ import annotations

from pathlib import Path

import pytest
from hydra import initialize_config_dir
from hydra.core.global_hydra import GlobalHydra

CONF = Path(__file__).resolve().parents[1] / "conf"


def pytest_collection_modifyitems(session, config, items):
    """Modules with the most `slow` tests first, each module's tests kept together and in order (its module
    fixtures built once): the workers of `pytest -n` (worksteal) start on the long tests and end on short ones, so
    neither waits alone on a long test at the end."""
    slow: dict[str, int] = {}
    for item in items:
        slow[item.module.__name__] = slow.get(item.module.__name__, 0) + (item.get_closest_marker("slow") is not None)
    order = {name: i for i, name in enumerate(slow)}
    items.sort(key=lambda item: (-slow[item.module.__name__], order[item.module.__name__]))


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
# module imports another. The one helper imported by name is warm_python.run_python, a drop-in for subprocess.run
# that module-level helpers of the tests call.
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
