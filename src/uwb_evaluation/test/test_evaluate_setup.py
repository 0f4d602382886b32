"""What uwb-evaluate evaluates with: the bound's environment when none is given, and --set."""

import numpy as np

from uwb_common.core.anchors import AnchorConstellation, load_anchors
from uwb_evaluation.core.free_space import free_space_around
from uwb_evaluation.evaluate_cli import load_setup, parse_arguments
from uwb_placement.core.bound import evaluate_bound
from uwb_placement.core.environment import load_environment
from uwb_placement.core.pairs import pair_indices, pairs_for


def test_free_space_around_the_anchors_gives_the_bound_of_an_empty_arena(config_dir):
    anchors = load_anchors(config_dir / "anchors" / "util_0426.yaml")
    arena = load_environment(config_dir / "environments" / "util_arena.yaml")  # a hall without obstacles
    points_m = np.array([[0.0, 0.0, 1.5], [2.0, -3.0, 0.5], [-2.5, 3.0, 2.5]])
    pairs = pair_indices(pairs_for("ring", anchors.ids), anchors.ids)
    free = evaluate_bound(free_space_around(anchors), points_m, anchors.positions_m, pairs, 0.1)
    expected = evaluate_bound(arena, points_m, anchors.positions_m, pairs, 0.1)
    np.testing.assert_allclose(free.rmse_m, expected.rmse_m, rtol=1e-12)


def test_anchors_on_one_plane_still_make_a_room_holding_them():
    anchors = AnchorConstellation("map", (0, 1, 2, 3), [[0, 0, 2.5], [5, 0, 2.5], [5, 4, 2.5], [0, 4, 2.5]])
    environment = free_space_around(anchors)
    assert environment.in_rooms(anchors.positions_m).all() and not environment.obstructions
    assert environment.frame_id == "map"


def setup_of(config_dir, *arguments):
    anchors = config_dir / "anchors" / "util_0426.yaml"
    return load_setup(*parse_arguments(["run.bag", "--anchors", str(anchors), "--output-dir", "out", *arguments]))


def test_without_an_environment_the_bound_is_the_los_one_for_the_filters_sigma(config_dir):
    setup = setup_of(config_dir)
    assert setup.sigma_m == setup.config.tdoa_std_m
    assert setup.bound_label == "LOS bound of the measured pairs" and not setup.environment.obstructions
    assert setup.group == "eskf.yaml"


def test_set_overrides_a_parameter_and_names_the_group(config_dir):
    setup = setup_of(config_dir, "--set", "tdoa_std_m=0.2", "--set", "zero_velocity_updates=false")
    assert setup.config.tdoa_std_m == 0.2 and setup.sigma_m == 0.2
    assert setup.config.zero_velocity_updates is False
    assert setup.group == "eskf.yaml tdoa_std_m=0.2 zero_velocity_updates=False"


def test_sigma_given_wins_over_the_filters(config_dir):
    assert setup_of(config_dir, "--sigma-m", "0.05", "--set", "tdoa_std_m=0.2").sigma_m == 0.05


def test_an_environment_given_is_the_bounds_and_named_in_its_label(config_dir):
    setup = setup_of(config_dir, "--environment", str(config_dir / "environments" / "util_arena.yaml"))
    assert setup.environment.name == "util_arena" and setup.bound_label == "bound in util_arena of the measured pairs"
