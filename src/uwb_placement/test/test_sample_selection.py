"""Sample selections: one set, a union of several, or several named with weights."""

import numpy as np
import pytest

from uwb_placement.core.environment import EnvironmentFileError, parse_environment

CORNER = {"kind": "points", "points": [[1.0, 1.0, 1.5]]}
LINE = {"kind": "trajectory", "waypoints": [[2.0, 4.0, 1.5], [8.0, 4.0, 1.5]], "spacing_m": 2.0}


@pytest.fixture
def environment(make_environment):
    return make_environment(samples={"corner": CORNER, "line": LINE,
                                     "both": {"kind": "union", "members": ["corner", "line"], "weights": [1, 3]}})


def test_a_union_gives_its_members_points_and_shares(environment):
    selection = environment.selection("both")
    assert selection.names == ("corner", "line") and selection.weights == (0.25, 0.75)
    assert len(selection.points_m) == 1 + 4
    np.testing.assert_allclose(selection.point_weights(), [0.25, 0.1875, 0.1875, 0.1875, 0.1875])


def test_a_spec_names_sets_with_weights_that_default_to_one(environment):
    selection = environment.selection("line, corner:2")
    assert selection.names == ("line", "corner") and selection.weights == pytest.approx((1 / 3, 2 / 3))
    assert selection.describe() == "line ×0.333, corner ×0.667"
    assert environment.selection(None).names == ("corner",)  # the default set


def test_a_union_s_points_are_what_samples_returns(environment):
    np.testing.assert_array_equal(environment.samples("both"), environment.selection("both").points_m)


def test_per_set_splits_values_in_the_sets_order(environment):
    parts = environment.selection("both").per_set(np.arange(5.0))
    assert [part.tolist() for part in parts] == [[0.0], [1.0, 2.0, 3.0, 4.0]]


@pytest.mark.parametrize(("spec", "message"), [
    ("line:0", "weight of sample set 'line' must be a finite number > 0, got '0'"),
    ("line:nan", "weight of sample set 'line' must be a finite number > 0"),
    ("line,line", "sample set 'line' named twice"),
    ("line,,corner", "empty sample set name"),
    ("both,line", "a union cannot be combined with other sets"),
    ("nowhere", "no sample set 'nowhere' (known: both, corner, line)"),
])
def test_a_bad_spec_is_refused_naming_the_problem(environment, spec, message):
    with pytest.raises(EnvironmentFileError, match=message.replace("(", r"\(").replace(")", r"\)")):
        environment.selection(spec)


@pytest.mark.parametrize(("union", "message"), [
    ({"kind": "union", "members": ["corner", "nowhere"]}, "samples.u: members[1]: no sample set 'nowhere'"),
    ({"kind": "union", "members": ["corner", "u"]}, "samples.u: members[1]: 'u' is a union itself"),
    ({"kind": "union", "members": ["corner", "corner"]}, "samples.u: members[1]: 'corner' is named twice"),
    ({"kind": "union", "members": ["corner", "line"], "weights": [1]}, "samples.u: weights: expected a list of 2"),
    ({"kind": "union", "members": ["corner", "line"], "weights": [1, -2]}, "samples.u: weights[1]: must be > 0.0"),
])
def test_a_bad_union_is_refused_when_the_file_loads(environment_document, union, message):
    with pytest.raises(EnvironmentFileError, match=message.replace("[", r"\[").replace("]", r"\]")):
        parse_environment(environment_document(samples={"corner": CORNER, "line": LINE, "u": union}), "test.yaml")


def test_the_cafeteria_s_design_set_is_its_five_routes_alike(cafeteria):
    selection = cafeteria.selection("all_routes")
    assert selection.names == ("trajectory", "cafeteria_loop", "hallway_out_and_back", "counter_to_hallway",
                               "cafeteria_west")
    assert selection.weights == pytest.approx((0.2,) * 5)
