"""The shipped UTIL flights (../shared/data/util) by day, and each day's anchor survey."""

from __future__ import annotations

import pathlib

REPO_ROOT = pathlib.Path(__file__).resolve().parents[1]
DATA_DIR = REPO_ROOT.parent / "shared" / "data" / "util"
FLIGHTS_BY_DAY = {
    "0426": ("0426-traj1", "0426-traj2", "0426-traj3", "0426-traj5", "0426-traj6", "0426-traj9", "0426-traj13",
             "0426-traj14"),
    "0425": ("0425-traj1", "0425-traj6", "0425-traj15", "0425-traj19"),
}
FLIGHTS = tuple(flight for flights in FLIGHTS_BY_DAY.values() for flight in flights)


def day_of(flight: str) -> str:
    return flight.split("-", 1)[0]


def anchors_path(data_dir: pathlib.Path, flight: str) -> pathlib.Path:
    """The anchor survey of the flight's day: replaying with another day's is a user's mistake."""
    return data_dir / f"anchors_{day_of(flight)}.yaml"
