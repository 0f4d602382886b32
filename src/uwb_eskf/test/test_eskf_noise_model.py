"""Measurement variance: the message's own, per-pair override, outside Γ, default."""

import math

import pytest

from uwb_eskf.core.noise import TdoaNoiseModel

RING = [(0, 1), (1, 2)]


def model():
    return TdoaNoiseModel(0.1, RING, 0.025, {(1, 2): 0.3})


def test_default_std_applies_to_nominal_pairs():
    assert math.isclose(model().variance_m2(0, 1), 0.01)


def test_pairs_outside_the_nominal_set_get_their_own_variance():
    assert model().variance_m2(3, 5) == 0.025


def test_per_pair_override_wins_over_the_nominal_set():
    assert math.isclose(model().variance_m2(1, 2), 0.09)


def test_positive_message_variance_wins_over_everything():
    assert model().variance_m2(1, 2, 0.5) == 0.5


@pytest.mark.parametrize("message_variance_m2", [0.0, -0.5, math.inf, math.nan])
def test_zero_or_invalid_message_variance_means_use_the_configured_one(message_variance_m2):
    assert math.isclose(model().variance_m2(0, 1, message_variance_m2), 0.01)


def test_without_a_nominal_set_every_pair_gets_the_default():
    assert math.isclose(TdoaNoiseModel(0.2).variance_m2(3, 5), 0.04)
