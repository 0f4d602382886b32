"""The shared anchor file format: what loads, and the errors that name file and entry."""

import numpy as np
import pytest

from uwb_common.core.anchors import AnchorConstellation, AnchorFileError, dump_anchors, load_anchors


@pytest.fixture
def util_anchors(config_dir):
    return config_dir / "anchors" / "util_0426.yaml"


def write(tmp_path, text):
    path = tmp_path / "anchors.yaml"
    path.write_text(text)
    return path


def load_error(tmp_path, text) -> str:
    with pytest.raises(AnchorFileError) as error:
        load_anchors(write(tmp_path, text))
    return str(error.value)


def test_util_constellation_loads_with_surveyed_positions(util_anchors):
    constellation = load_anchors(util_anchors)
    assert constellation.frame_id == "map"
    assert constellation.ids == tuple(range(8))
    np.testing.assert_allclose(constellation.position_m(3), [4.0313, -4.3533, 3.1841])


def test_positions_are_read_only(util_anchors):
    constellation = load_anchors(util_anchors)
    with pytest.raises(ValueError):
        constellation.positions_m[0, 0] = 1.0


def test_unknown_anchor_lookup_names_the_id_and_file(util_anchors):
    with pytest.raises(KeyError, match=r"anchor 42 is not in .*util_0426.yaml"):
        load_anchors(util_anchors).index_of(42)


def test_dumped_file_loads_back_identically(tmp_path):
    original = AnchorConstellation("world", (7, 2), np.array([[1.0, 2.0, 3.0], [-1.5, 0.25, 2.75]]))
    dump_anchors(original, tmp_path / "out.yaml", comment="written by a test")
    loaded = load_anchors(tmp_path / "out.yaml")
    assert (loaded.frame_id, loaded.ids) == ("world", (7, 2))
    np.testing.assert_allclose(loaded.positions_m, original.positions_m)


def test_missing_file_is_named(tmp_path):
    with pytest.raises(AnchorFileError, match=r"nothere\.yaml: cannot read anchor file"):
        load_anchors(tmp_path / "nothere.yaml")


def test_invalid_yaml_is_reported(tmp_path):
    assert "not valid YAML" in load_error(tmp_path, "frame_id: map\nanchors: [\n")


def test_duplicate_id_names_both_entries(tmp_path):
    message = load_error(
        tmp_path,
        "frame_id: map\nanchors:\n  - {id: 1, position: [0, 0, 0]}\n  - {id: 1, position: [1, 0, 0]}\n",
    )
    assert "anchors.yaml: anchors[1]: duplicate id 1 (first defined in anchors[0])" in message


def test_missing_position_names_the_entry(tmp_path):
    message = load_error(tmp_path, "frame_id: map\nanchors:\n  - {id: 0, position: [0, 0, 0]}\n  - {id: 3}\n")
    assert "anchors[1]: missing 'position'" in message


def test_missing_frame_id_is_rejected(tmp_path):
    message = load_error(tmp_path, "anchors:\n  - {id: 0, position: [0, 0, 0]}\n")
    assert "'frame_id' must be a non-empty string" in message


def test_empty_anchor_list_is_rejected(tmp_path):
    assert "'anchors' must be a non-empty list" in load_error(tmp_path, "frame_id: map\nanchors: []\n")


@pytest.mark.parametrize("value", [".nan", ".inf", "-.inf", "abc", "null"])
def test_non_finite_coordinate_names_entry_and_axis(tmp_path, value):
    message = load_error(tmp_path, f"frame_id: map\nanchors:\n  - {{id: 5, position: [0, {value}, 1]}}\n")
    assert "anchors[0] (id 5): position y must be a finite number" in message


def test_position_with_two_coordinates_is_rejected(tmp_path):
    message = load_error(tmp_path, "frame_id: map\nanchors:\n  - {id: 5, position: [0, 1]}\n")
    assert "'position' must be a list [x, y, z] in metres" in message


@pytest.mark.parametrize("value", ["-1", "256", "1.5", "true", "'a'"])
def test_id_outside_uint8_is_rejected(tmp_path, value):
    message = load_error(tmp_path, f"frame_id: map\nanchors:\n  - {{id: {value}, position: [0, 0, 0]}}\n")
    assert "'id' must be an integer in 0..255" in message


def test_misspelt_key_is_rejected_not_ignored(tmp_path):
    message = load_error(tmp_path, "frame_id: map\nanchors:\n  - {id: 0, positon: [0, 0, 0]}\n")
    assert "anchors[0]: unknown key(s) positon" in message


def test_shipped_util_constellation_matches_the_dataset_survey(util_anchors, util_data_dir):
    shipped, surveyed = load_anchors(util_anchors), load_anchors(util_data_dir / "anchors_0426.yaml")
    assert shipped.ids == surveyed.ids
    np.testing.assert_array_equal(shipped.positions_m, surveyed.positions_m)


def test_constellation_with_a_repeated_id_names_it():
    with pytest.raises(ValueError, match=r"request\.anchors: anchor id\(s\) 3 given more than once"):
        AnchorConstellation("map", (3, 1, 3), np.zeros((3, 3)), source="request.anchors")


def test_constellation_with_fewer_positions_than_ids_is_refused():
    with pytest.raises(ValueError, match="3 anchor ids for 2 positions"):
        AnchorConstellation("map", (0, 1, 2), np.zeros((2, 3)))
