"""Environment files load into the model, and every problem is named with file and entry."""

import numpy as np
import pytest
import yaml

from uwb_placement.core.environment import EnvironmentFileError, load_environment, parse_environment
from uwb_placement.core.mounting import mounting_candidates


@pytest.mark.parametrize("name", ["util_arena", "cafeteria_hallway", "staircase"])
def test_shipped_environments_load(environments_dir, name):
    environment = load_environment(environments_dir / f"{name}.yaml")
    assert environment.name == name
    assert len(environment.samples()) > 0


def test_cafeteria_trajectory_has_22_points_from_the_centre_to_the_hallway_end(cafeteria):
    points = cafeteria.samples("trajectory")
    cafeteria_room, hallway = cafeteria.room("cafeteria"), cafeteria.room("hallway")
    assert len(points) == 22
    assert points[0][:2] == pytest.approx(np.add(cafeteria_room.min_m, cafeteria_room.max_m)[:2] / 2)
    assert hallway.max_m[0] - points[-1][0] <= 0.5
    assert hallway.min_m[1] < points[-1][1] < hallway.max_m[1]


def test_cafeteria_furniture_shadows_anchor_positions_along_most_of_the_trajectory(cafeteria):
    # Furniture off the route (in far corners) would leave NLOS unexercised: at most points,
    # the metal obstacles must cut the links to at least a tenth of the mounting candidates.
    samples, candidates = cafeteria.samples("trajectory"), mounting_candidates(cafeteria)
    metal = [column for column, box in enumerate(cafeteria.obstructions) if box.material == "metal"]
    hits = cafeteria.box_arrays.segments_hit(np.repeat(candidates, len(samples), axis=0),
                                             np.tile(samples, (len(candidates), 1)))
    shadowed_share = hits[:, metal].any(axis=1).reshape(len(candidates), len(samples)).mean(axis=0)
    assert (shadowed_share >= 0.10).mean() > 0.5


def test_cafeteria_spans_more_than_25_m(cafeteria):
    low, high = cafeteria.bounds_m()
    assert high[0] - low[0] > 25.0


def test_staircase_has_two_floors(environments_dir):
    staircase = load_environment(environments_dir / "staircase.yaml")
    floors = {room.min_m[2] for room in staircase.rooms}
    assert len(floors) >= 2


def test_material_override_replaces_the_default(make_environment):
    environment = make_environment(materials={"metal": {"tag_excess_delay_m": 0.5, "blocks": True}})
    assert environment.materials["metal"].tag_link.excess_delay_m == 0.5
    assert environment.materials["metal"].blocks
    assert environment.materials["metal"].tag_link.std_m == pytest.approx(0.353)


def test_oriented_wall_becomes_a_rotated_thin_box(make_environment):
    environment = make_environment(walls=[{"name": "diagonal", "from": [1, 1], "to": [3, 3], "z": [0, 3],
                                           "thickness_m": 0.2}])
    wall = environment.obstructions[0]
    assert wall.yaw_rad == pytest.approx(0.7853981634)
    assert wall.half_extents_m[0] == pytest.approx(2**0.5)
    assert wall.material == "concrete_wall"


@pytest.mark.parametrize(
    ("overrides", "message"),
    [
        ({"obstacles": [{"name": "fridge", "min": [1, 1, 0], "max": [2, 2, 2], "material": "steel"}]},
         "test.yaml: obstacles[0] (fridge): unknown material 'steel'"),
        ({"obstacles": [{"name": "box", "min": [2, 1, 0], "max": [1, 2, 2], "material": "metal"}]},
         "test.yaml: obstacles[0] (box): min [2.0, 1.0, 0.0] must be below max"),
        ({"mounting": [{"name": "m", "kind": "room_walls", "room": "kitchen", "z": [0, 1], "spacing_m": 1,
                        "clearance_m": 0}]},
         "test.yaml: mounting[0] (m): unknown room 'kitchen'"),
        ({"mounting": [{"name": "m", "kind": "room_walls", "room": "room", "z": [0.3, 3.5], "spacing_m": 1,
                        "clearance_m": 0}]},
         "test.yaml: mounting[0] (m): z [0.3, 3.5] leaves room 'room' (0.0 to 3.0 m high)"),
        ({"mounting": [{"name": "m", "kind": "floor", "spacing_m": 1, "clearance_m": 0}]},
         "test.yaml: mounting[0] (m): kind must be one of room_walls, ceiling, wall"),
        ({"samples": {"s": {"kind": "points", "points": [[20.0, 4.0, 1.0]]}}},
         "test.yaml: samples.s: point 0 [20.0, 4.0, 1.0] is outside every room"),
        ({"samples": {"s": {"kind": "trajectory", "waypoints": [[1, 1, 1]], "spacing_m": 1}}},
         "test.yaml: samples.s: waypoints: a trajectory needs at least 2 waypoints"),
        ({"samples": {"s": {"kind": "trajectory", "waypoints": [[1, 1, 1], [1, 1, 1]], "spacing_m": 1}}},
         "test.yaml: samples.s: waypoints: all 2 are the same point (zero length)"),
        ({"samples": {}}, "test.yaml: samples: needs at least one sample set"),
        ({"samples": {"s": {"kind": "grid", "region": [0, 10, 0, 8], "height_m": 1.0, "resolution_m": 0.001}}},
         "test.yaml: samples.s: a 10000 × 8000 grid at 0.001 m has more than 1000000 cells"),
        ({"rooms": [{"name": "room", "min": [0, 0, 0], "max": [10, 8, 3], "colour": "red"}]},
         "test.yaml: rooms[0] (room): unknown key(s) colour"),
        ({"default_samples": "nowhere"}, "test.yaml: default_samples: no sample set 'nowhere'"),
        ({"obstacles": [{"name": "bin", "min": [1, 1, 0], "max": [2, 2, 1], "material": "plastic"},
                        {"name": "bin", "min": [3, 1, 0], "max": [4, 2, 1], "material": "plastic"}]},
         "test.yaml: obstacles[1]: duplicate name 'bin' (first in obstacles[0])"),
    ],
    ids=["unknown-material", "inverted-box", "unknown-room", "mounting-above-the-room", "unknown-mounting-kind",
         "sample-outside", "short-trajectory", "zero-length-trajectory", "no-samples", "oversized-grid", "unknown-key",
         "unknown-default", "duplicate-obstacle"],
)
def test_invalid_entry_is_named_with_its_problem(environment_document, overrides, message):
    with pytest.raises(EnvironmentFileError) as error:
        parse_environment(environment_document(**overrides), "test.yaml")
    assert message in str(error.value)


def test_sample_point_inside_an_obstacle_is_rejected(environment_document):
    fridge = {"name": "fridge", "min": [4, 3, 0], "max": [6, 5, 2], "material": "metal"}
    document = environment_document(obstacles=[fridge])
    with pytest.raises(EnvironmentFileError, match=r"samples.centre: point 0 .* is inside an obstacle or wall"):
        parse_environment(document, "test.yaml")


def test_missing_file_is_named(tmp_path):
    with pytest.raises(EnvironmentFileError, match=r"nothing\.yaml: cannot read environment file"):
        load_environment(tmp_path / "nothing.yaml")


def test_invalid_yaml_is_named(tmp_path):
    path = tmp_path / "broken.yaml"
    path.write_text("rooms: [unclosed\n")
    with pytest.raises(EnvironmentFileError, match=r"broken\.yaml: not valid YAML"):
        load_environment(path)


def test_file_round_trip_through_yaml(tmp_path, environment_document):
    path = tmp_path / "room.yaml"
    path.write_text(yaml.safe_dump(environment_document()))
    assert load_environment(path).source == str(path)


def test_wall_mounting_line_of_zero_length_is_refused(environment_document):
    document = environment_document(mounting=[{"name": "dot", "kind": "wall", "from": [1, 1], "to": [1, 1], "z": [0, 1],
                                           "spacing_m": 0.5, "clearance_m": 0.1}])
    with pytest.raises(EnvironmentFileError, match=r"mounting\[0\] \(dot\): 'from' and 'to' are the same point"):
        parse_environment(document, "test.yaml")
