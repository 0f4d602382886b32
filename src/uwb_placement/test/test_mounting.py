"""Mounting candidates respect rooms, openings and clearances; the trivial baseline layout."""

import numpy as np
import pytest

from uwb_placement.core.environment import EnvironmentFileError, load_environment
from uwb_placement.core.mounting import corner_midpoint_layout, mounting_candidates


def test_candidates_keep_their_clearance_from_walls_and_obstacles(cafeteria):
    candidates = mounting_candidates(cafeteria)
    assert cafeteria.in_rooms(candidates, 1e-6).all()
    assert not cafeteria.box_arrays.contains(candidates, 0.09).any()


def test_no_candidate_floats_in_the_opening_between_touching_rooms(cafeteria):
    candidates = mounting_candidates(cafeteria)
    in_opening = (np.abs(candidates[:, 0] - 12.0) < 0.2) & (candidates[:, 1] > 4.2) & (candidates[:, 1] < 5.8)
    assert not in_opening.any()
    assert ((np.abs(candidates[:, 1] - 4.1) < 1e-6) & (candidates[:, 0] > 12.0)).any()  # hallway side wall


def test_staircase_candidates_stay_on_the_stairwell_walls(environments_dir):
    candidates = mounting_candidates(load_environment(environments_dir / "staircase.yaml"))
    assert (candidates[:, 0] <= 3.0).all()
    assert candidates[:, 2].max() > 5.5 and candidates[:, 2].min() < 0.5  # both floors


def test_ceiling_candidates_sit_below_the_top_by_the_clearance(util_arena):
    candidates = mounting_candidates(util_arena)
    assert np.isclose(candidates[:, 2], 3.3).sum() > 20


def test_corner_midpoint_layout_picks_distinct_candidates_in_every_room(cafeteria):
    candidates = mounting_candidates(cafeteria)
    layout = corner_midpoint_layout(cafeteria, candidates, 8)
    assert len(set(layout.tolist())) == 8
    assert (candidates[layout, 0] > 12.0).sum() == 4  # the hallway's corners


def test_a_mounting_surface_outside_every_room_is_refused_by_name(make_environment):
    environment = make_environment(mounting=[
        {"name": "walls", "kind": "room_walls", "room": "room", "z": [0.3, 2.7], "spacing_m": 1.0, "clearance_m": 0.1},
        {"name": "car_park", "kind": "wall", "from": [20.0, 0.0], "to": [20.0, 5.0], "z": [0.3, 2.7],
         "spacing_m": 1.0, "clearance_m": 0.1},
    ])
    with pytest.raises(EnvironmentFileError, match=r"test\.yaml: mounting surface 'car_park' leaves no candidate"):
        mounting_candidates(environment)
