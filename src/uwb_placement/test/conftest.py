"""Shared fixtures: the shipped environments and small in-memory ones."""

import pathlib

import pytest

from uwb_placement.core.environment import load_environment, parse_environment

ENVIRONMENTS = pathlib.Path(__file__).resolve().parents[3] / "config" / "environments"


@pytest.fixture(scope="session")
def environments_dir() -> pathlib.Path:
    return ENVIRONMENTS


@pytest.fixture(scope="session")
def cafeteria():
    return load_environment(ENVIRONMENTS / "cafeteria_hallway.yaml")


@pytest.fixture(scope="session")
def util_arena():
    return load_environment(ENVIRONMENTS / "util_arena.yaml")


def minimal_document(**overrides) -> dict:
    """A valid environment document (one 10 × 8 × 3 m room) with top-level keys replaced."""
    document = {
        "name": "test_room",
        "rooms": [{"name": "room", "min": [0.0, 0.0, 0.0], "max": [10.0, 8.0, 3.0]}],
        "mounting": [{"name": "walls", "kind": "room_walls", "room": "room", "z": [0.3, 2.7],
                      "spacing_m": 1.0, "clearance_m": 0.1}],
        "samples": {"centre": {"kind": "points", "points": [[5.0, 4.0, 1.5]]}},
    }
    document.update(overrides)
    return document


@pytest.fixture
def environment_document():
    """`minimal_document` as a fixture: call it with top-level keys to replace."""
    return minimal_document


@pytest.fixture
def make_environment():
    def make(**overrides):
        return parse_environment(minimal_document(**overrides), "test.yaml")
    return make
