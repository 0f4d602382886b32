"""Root conftest: every test process gets loopback-only DDS and a private ROS domain, and
tests find the workspace's config and the shared real data through these fixtures.

Hypothesis runs the same examples every time by default (profile "repeatable"), so a test run
passes or fails for what changed, not by chance; `--hypothesis-profile=explore` searches anew
with more examples, for hunting (a failure it finds belongs in an @example or a named test).
"""

import pathlib

import pytest
from hypothesis import settings

pytest_plugins = ["uwb_common.testing.plugin", "uwb_bag.testing"]

settings.register_profile("repeatable", derandomize=True)
settings.register_profile("explore", derandomize=False, max_examples=500)
settings.load_profile("repeatable")

REPO_ROOT = pathlib.Path(__file__).resolve().parent


@pytest.fixture(scope="session")
def config_dir() -> pathlib.Path:
    """The workspace's config/ (parameter files, anchors, environments)."""
    return REPO_ROOT / "config"


@pytest.fixture(scope="session")
def util_data_dir() -> pathlib.Path:
    """The four real UTIL flights and their anchors (../shared/data/util, read-only)."""
    path = REPO_ROOT.parent / "shared" / "data" / "util"
    if not (path / "anchors_0426.yaml").is_file():
        pytest.fail(f"the shared UTIL flights are missing: expected them in {path}")
    return path
