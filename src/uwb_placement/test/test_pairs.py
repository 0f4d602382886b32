"""Pair sets: disjoint, TDoA2 ring, all pairs, explicit lists, and their errors."""

import pytest

from uwb_placement.core.pairs import PairSpecError, pair_indices, pairs_for


def test_ring_pairs_ascending_ids_and_closes_on_the_first():
    assert pairs_for("ring", [7, 2, 5, 0]) == [(0, 2), (2, 5), (5, 7), (7, 0)]


def test_disjoint_pairs_neighbours_in_id_order():
    assert pairs_for("disjoint", [3, 1, 0, 2]) == [(0, 1), (2, 3)]


def test_disjoint_pairs_need_an_even_count():
    with pytest.raises(PairSpecError, match="even number of anchors, got 3"):
        pairs_for("disjoint", [0, 1, 2])


def test_all_pairs_count_is_n_choose_2():
    assert len(pairs_for("all", range(8))) == 28


def test_explicit_pairs_keep_their_order():
    assert pairs_for("1-0, 2-3", [0, 1, 2, 3]) == [(1, 0), (2, 3)]


@pytest.mark.parametrize(
    ("spec", "message"),
    [("0-9", "names anchor 9"), ("0-0", "with itself"), ("0-1,1-0", "listed twice"), ("rings", "expected disjoint")],
)
def test_bad_explicit_pairs_are_refused_with_a_reason(spec, message):
    with pytest.raises(PairSpecError, match=message):
        pairs_for(spec, [0, 1, 2, 3])


def test_pair_indices_map_ids_to_rows():
    assert pair_indices([(5, 2)], [2, 5]).tolist() == [[1, 0]]
