"""The environment's NLOS model in the emulated radio: what the bound assumes is what the sniffer hears."""

from __future__ import annotations

import numpy as np
import pytest

from lps_driver.core.clock_mapping import SnifferClockUnwrapper
from lps_driver.core.frames import FrameReader
from lps_driver.core.packets import PacketDecoder
from lps_driver.core.tdoa_engine import TdoaEngine
from lps_driver.emulator.radio import RadioScenario, RadioWorld, positions_by_id
from uwb_common.core.anchors import AnchorConstellation
from uwb_evaluation.core.nlos_channel import NlosChannel
from uwb_placement.core.environment import parse_environment
from uwb_placement.core.links import tag_link_stats

TAG_M = (2.0, 2.0, 1.2)
# Anchor 3 sees the tag through the box at x 3.0-3.4; the others have a clear line.
ANCHORS_M = {0: (0.1, 0.1, 2.5), 1: (0.1, 3.9, 0.5), 2: (2.0, 0.1, 0.5), 3: (5.9, 2.0, 1.2), 4: (2.0, 3.9, 2.5)}


def room_with_a_box(material: dict) -> object:
    return parse_environment({
        "name": "room", "frame_id": "map", "materials": {"box_material": material},
        "rooms": [{"name": "room", "min": [0.0, 0.0, 0.0], "max": [6.0, 4.0, 3.0]}],
        "obstacles": [{"name": "box", "min": [3.0, 1.5, 0.0], "max": [3.4, 2.5, 2.0], "material": "box_material"}],
        "mounting": [{"name": "walls", "kind": "room_walls", "room": "room", "z": [0.3, 2.8], "spacing_m": 1.0,
                      "clearance_m": 0.1}],
        "samples": {"here": {"kind": "points", "points": [list(TAG_M)]}},
        "default_samples": "here",
    })


METAL = {"tag_excess_delay_m": 0.375, "tag_std_m": 0.353, "anchor_excess_delay_m": 0.018, "anchor_std_m": 0.119}


class StandingTag:
    def position_m(self, time_s: float) -> tuple[float, float, float]:
        return TAG_M


def constellation() -> AnchorConstellation:
    return AnchorConstellation("map", tuple(ANCHORS_M), np.array(list(ANCHORS_M.values())))


def emulated_world(environment, noise_m: float = 0.0) -> RadioWorld:
    anchors = constellation()
    return RadioWorld(RadioScenario(anchor_positions_m=positions_by_id(anchors), trajectory=StandingTag(),
                                    protocol="tdoa3", noise_stddev_m=noise_m,
                                    tag_link_error=NlosChannel(environment, anchors), seed=3))


def test_channel_gives_the_links_the_placement_bound_uses():
    environment = room_with_a_box(METAL)
    anchors = constellation()
    channel = NlosChannel(environment, anchors)
    stats = tag_link_stats(environment, np.array([TAG_M]), anchors.positions_m)
    for k, anchor_id in enumerate(anchors.ids):
        delay_m, std_m, blocked = channel(anchor_id, TAG_M)
        assert delay_m == pytest.approx(stats.excess_delay_m[0, k])
        assert std_m == pytest.approx(np.sqrt(stats.variance_m2[0, k]))
        assert blocked == bool(stats.blocked[0, k])
    assert channel(3, TAG_M)[:2] == pytest.approx((0.375, 0.353), abs=1e-6)
    assert channel(0, TAG_M) == (0.0, 0.0, False)


def test_tdoas_through_metal_carry_its_excess_delay_and_spread():
    world = emulated_world(room_with_a_box(METAL), noise_m=0.05)
    reader, decoder, unwrapper, engine = FrameReader(), PacketDecoder(), SnifferClockUnwrapper(), TdoaEngine()
    through_metal, clear = [], []  # errors of the TDOAs with anchor 3 (signed as its range's), without it
    for reception in world.receptions(4.0):
        for frame in reader.feed(reception.sniffer_frame()):
            measurement = engine.process(decoder.decode(frame), unwrapper.unwrap(frame.rx_timestamp_ticks))
            if measurement is None:
                continue
            pair = (measurement.reference_id, measurement.sender_id)
            error_m = measurement.distance_diff_m - world.true_distance_diff_m(TAG_M, *pair[::-1])
            if 3 in pair:
                through_metal.append(error_m if pair[1] == 3 else -error_m)
            else:
                clear.append(error_m)
    assert len(through_metal) > 100 and len(clear) > 100
    assert np.mean(through_metal) == pytest.approx(0.375, abs=0.08)
    assert np.std(through_metal) == pytest.approx(np.hypot(0.353, 0.05 * np.sqrt(2)), rel=0.3)
    assert np.mean(clear) == pytest.approx(0.0, abs=0.02)
    assert np.std(clear) == pytest.approx(0.05 * np.sqrt(2), rel=0.3)


def test_a_blocking_obstacle_silences_the_anchor_behind_it():
    world = emulated_world(room_with_a_box({**METAL, "blocks": True}))
    heard = {reception.anchor_id for reception in world.receptions(1.0)}
    assert heard == {0, 1, 2, 4}
