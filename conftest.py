"""Root conftest: every test process gets loopback-only DDS and a private ROS domain, and
tests find the workspace's config and the shared real data through these fixtures."""

import pathlib

import pytest

pytest_plugins = ["uwb_common.testing.plugin"]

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
