"""The TDOA engine reproduces the true distance differences and applies its rejection rules."""

import math
import random

import pytest

from lps_driver.core.clock_mapping import SnifferClockUnwrapper
from lps_driver.core.dw1000 import ANCHOR_TIMESTAMP_MODULUS, TICK_FREQUENCY_HZ
from lps_driver.core.frames import FrameReader
from lps_driver.core.packets import TDOA3_TYPE, AnchorPacket, PacketDecoder, RemoteReport
from lps_driver.core.sniffer_pipeline import SnifferPipeline
from lps_driver.core.tdoa_engine import Rejection, TdoaEngine
from lps_driver.emulator.radio import DeviceClock


def run_engine(world, duration_s: float, engine: TdoaEngine | None = None):
    """(measurement, reception) pairs from feeding the world's frames through reader, decoder, engine."""
    engine = engine or TdoaEngine()
    reader, decoder, unwrapper, results = FrameReader(), PacketDecoder(), SnifferClockUnwrapper(), []
    for reception in world.receptions(duration_s):
        for frame in reader.feed(reception.sniffer_frame()):
            packet = decoder.decode(frame)
            measurement = engine.process(packet, unwrapper.unwrap(frame.rx_timestamp_ticks))
            if measurement is not None:
                results.append((measurement, reception))
    return engine, results


def rms_error_m(world, results) -> float:
    errors = [m.distance_diff_m - world.true_distance_diff_m(r.tag_position_m, m.sender_id, m.reference_id)
              for m, r in results]
    return math.sqrt(sum(e * e for e in errors) / len(errors))


@pytest.mark.parametrize("protocol", ["tdoa2", "tdoa3"])
def test_distance_differences_match_truth_with_clocks_drifting_tens_of_ppm(make_world, protocol):
    # Anchors within ±30 ppm, the sniffer at +15 ppm: relative offsets up to 45 ppm. Three
    # seconds span 45 wraps of the anchors' 32-bit timestamps.
    world = make_world(protocol, anchor_clock_ppm_limit=30.0, anchor_drift_ppm_per_s_limit=0.2,
                       sniffer_clock_ppm=15.0, seed=4)
    _, results = run_engine(world, 3.0)
    assert len(results) > 900
    assert rms_error_m(world, results) < 0.01


def test_sniffer_40_bit_wrap_costs_no_measurement(make_world):
    world = make_world("tdoa3", seed=9)
    # The sniffer's 40-bit clock wraps one second into the run.
    world.sniffer_clock = DeviceClock((1 << 40) - round(TICK_FREQUENCY_HZ), world.sniffer_clock.offset_ppm)
    engine, results = run_engine(world, 2.0)
    assert engine.rejections["clock correction not reliable yet"] == 16  # only each anchor's first two packets
    assert rms_error_m(world, results) < 0.01


def test_tdoa2_pairs_follow_the_tdma_ring(make_world):
    _, results = run_engine(make_world("tdoa2", seed=2), 1.0)
    pairs = {(m.reference_id, m.sender_id) for m, _ in results}
    assert pairs == {((k - 1) % 8, k) for k in range(8)}


def test_no_measurement_until_each_anchor_clock_is_reliable(make_world):
    engine, results = run_engine(make_world("tdoa2", seed=1), 0.06)  # three to four packets per anchor
    assert engine.rejections["clock correction not reliable yet"] == 16  # two packets from each of 8 anchors
    assert {measurement.sender_id for measurement, _ in results} == set(range(8))


def test_reference_older_than_a_32_bit_wrap_is_rejected():
    engine = TdoaEngine()
    period = 1_000_000_000  # anchor ticks between packets (~16 ms); clocks at the same rate
    reference_rx = 5_000_000_000
    for k in range(3):  # anchor 1 is heard three times, then never again
        engine.process(AnchorPacket(TDOA3_TYPE, 1, k, k * period, (), None), reference_rx + k * period)
    last_reference_rx = reference_rx + 2 * period
    sender_rx = last_reference_rx + ANCHOR_TIMESTAMP_MODULUS + 1000
    for k in range(3):
        rx = sender_rx + (k - 2) * period
        report = RemoteReport(1, 2, (rx - 500_000) % ANCHOR_TIMESTAMP_MODULUS, 1000)
        result = engine.process(AnchorPacket(TDOA3_TYPE, 2, k, rx, (report,), None), rx)
    assert result is None
    assert engine.rejections["reference packet older than a 32-bit wrap"] >= 1


def test_distance_difference_beyond_the_anchor_baseline_is_rejected(make_world, anchors_m):
    # A 40 m NLOS detour on anchor 3 makes every pair with it impossible geometrically.
    engine, results = run_engine(make_world("tdoa2", nlos_bias_m={3: 40.0}, seed=5), 1.0)
    assert engine.rejections["distance difference beyond the anchor baseline"] > 0
    assert all(3 not in (m.sender_id, m.reference_id) for m, _ in results)
    baseline_m = max(math.dist(a, b) for a in anchors_m.values() for b in anchors_m.values())
    assert all(abs(m.distance_diff_m) <= baseline_m for m, _ in results)


def test_least_recently_heard_anchor_is_evicted_beyond_the_context_limit():
    engine = TdoaEngine(max_anchors=4)
    for anchor_id in range(6):
        engine.process(AnchorPacket(TDOA3_TYPE, anchor_id, 0, 0, (), None), 1000 * anchor_id)
    assert sorted(engine.clock_offsets_ppm()) == [2, 3, 4, 5]


def test_clock_offsets_are_reported_per_anchor_in_ppm(make_world):
    world = make_world("tdoa3", seed=6)
    engine, _ = run_engine(world, 1.0)
    sniffer = world.sniffer_clock.offset_ppm
    for anchor_id, offset_ppm in engine.clock_offsets_ppm().items():
        expected = ((1 + sniffer * 1e-6) / (1 + world.anchors[anchor_id].clock.rate_ppm(1.0) * 1e-6) - 1) * 1e6
        assert abs(offset_ppm - expected) < 0.05



def corrupted_frames(make_world, protocol: str, duration_s: float, share: float, seed: int) -> list[bytes]:
    """The world's frames with one random byte overwritten in `share` of them (the framing has
    no checksum)."""
    rng = random.Random(seed)
    frames = []
    for reception in make_world(protocol, seed=9).receptions(duration_s):
        frame = bytearray(reception.sniffer_frame())
        if rng.random() < share:
            frame[rng.randrange(len(frame))] = rng.randrange(256)
        frames.append(bytes(frame))
    return frames


def largest_excess_over_geometry_m(frames, engine, anchors_m) -> float:
    """The most any TDOA between surveyed anchors exceeds their distance (m)."""
    pipeline, excess = SnifferPipeline(engine), 0.0
    for index, frame in enumerate(frames):
        for measurement in pipeline.feed(frame, 1e9 + 0.001 * index):
            a, b = anchors_m.get(measurement.reference_id), anchors_m.get(measurement.sender_id)
            if a is not None and b is not None:
                excess = max(excess, abs(measurement.distance_diff_m) - math.dist(a, b))
    return excess


def test_with_surveyed_anchors_a_corrupted_time_of_flight_cannot_give_an_impossible_tdoa(make_world, anchors_m):
    frames = corrupted_frames(make_world, "tdoa2", 20.0, share=0.02, seed=3)
    assert largest_excess_over_geometry_m(frames, TdoaEngine(), anchors_m) > 10.0  # what the survey prevents
    surveyed = TdoaEngine(surveyed_m=anchors_m)
    assert largest_excess_over_geometry_m(frames, surveyed, anchors_m) <= 0.2
    assert surveyed.rejections[Rejection.TOF_DISAGREES] > 0
