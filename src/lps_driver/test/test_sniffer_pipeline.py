"""The pipeline stamps TDOA with arrival times, learns anchor positions from LPP and reports its health."""

import math

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from lps_driver.core.packets import MalformedReason
from lps_driver.core.sniffer_pipeline import SnifferPipeline
from lps_driver.core.tdoa_engine import Rejection
from lps_driver.emulator.packets import encode_frame, encode_lpp_position, encode_tdoa2

HOST_EPOCH_S = 1_800_000_000.0


def feed_world(pipeline, world, duration_s, latency_s=0.001):
    results = []
    for reception in world.receptions(duration_s):
        results += pipeline.feed(reception.sniffer_frame(), HOST_EPOCH_S + reception.time_s + latency_s)
    return results


def test_stamps_are_the_arrival_times_despite_jittery_reads(make_world):
    world = make_world("tdoa2", seed=11)
    pipeline = SnifferPipeline()
    arrivals_s, results = {}, []
    for k, reception in enumerate(world.receptions(3.0)):
        arrival_s = HOST_EPOCH_S + reception.time_s
        arrivals_s.setdefault(reception.anchor_id, []).append(arrival_s)
        read_latency_s = 0.0005 + (k % 7) * 0.001  # never early, often late
        results += pipeline.feed(reception.sniffer_frame(), arrival_s + read_latency_s)
    settled = [m for m in results if m.host_time_s > HOST_EPOCH_S + 1.0]
    assert len(settled) > 900
    for measurement in settled:
        nearest_s = min(arrivals_s[measurement.sender_id], key=lambda t: abs(t - measurement.host_time_s))
        assert abs(measurement.host_time_s - nearest_s - 0.0005) < 0.0002


def test_anchor_positions_come_from_the_lpp_blocks(make_world, anchors_m):
    pipeline = SnifferPipeline()
    feed_world(pipeline, make_world("tdoa3", seed=2), 0.2)
    positions = pipeline.anchor_positions()
    assert sorted(positions) == sorted(anchors_m)
    assert all(abs(positions[a][k] - anchors_m[a][k]) < 1e-5 for a in anchors_m for k in range(3))


def test_standalone_lpp_packet_sets_the_destination_anchors_position():
    pipeline = SnifferPipeline()
    pipeline.feed(encode_frame(0, 0x20, 9, encode_lpp_position((1.0, 2.0, 3.0))), HOST_EPOCH_S)
    assert pipeline.anchor_positions() == {9: (1.0, 2.0, 3.0)}


def test_health_reports_rates_since_the_previous_report(make_world):
    pipeline = SnifferPipeline()
    world = make_world("tdoa2", seed=3)
    receptions = world.receptions(2.0)
    for reception in receptions:
        pipeline.feed(reception.sniffer_frame(), HOST_EPOCH_S + reception.time_s)
        if reception.time_s > 1.0:
            break
    pipeline.health(HOST_EPOCH_S + 1.0)
    for reception in receptions:
        pipeline.feed(reception.sniffer_frame(), HOST_EPOCH_S + reception.time_s)
    health = pipeline.health(HOST_EPOCH_S + 2.0)
    assert 470 < health.frame_rate_hz < 485  # 8 anchors at 59.5 Hz
    assert all(58 <= anchor.packet_rate_hz <= 61 for anchor in health.anchors.values())
    assert all(abs(anchor.clock_offset_ppm) < 40 for anchor in health.anchors.values())
    assert health.sniffer_drift_ppm is not None


def test_restart_drops_the_partial_frame_and_the_old_clock(make_world):
    pipeline = SnifferPipeline()
    feed_world(pipeline, make_world("tdoa2", seed=4), 0.5)
    pipeline.feed(b"\xbc\x01\x02", HOST_EPOCH_S + 1.0)
    pipeline.restart()
    # A new session: the first packets of each anchor give no TDOA until its clock is learnt again.
    assert feed_world(pipeline, make_world("tdoa2", seed=5), 0.02) == []
    assert pipeline.health(HOST_EPOCH_S + 2.0).bytes_skipped >= 3


_STREAMS = {}


def recorded_stream(make_world, protocol: str) -> bytes:
    if protocol not in _STREAMS:
        _STREAMS[protocol] = b"".join(r.sniffer_frame() for r in make_world(protocol, seed=8).receptions(0.3))
    return _STREAMS[protocol]


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(protocol=st.sampled_from(["tdoa2", "tdoa3"]),
       corruptions=st.lists(st.tuples(st.integers(0, 10**6), st.integers(0, 255), st.sampled_from("xdi")),
                            max_size=30),
       chunk_size=st.integers(1, 700), host_times=st.lists(st.floats(-1e9, 1e10), min_size=1, max_size=5))
def test_corrupted_streams_and_erratic_host_clocks_never_raise(make_world, protocol, corruptions, chunk_size,
                                                                host_times):
    stream = bytearray(recorded_stream(make_world, protocol))
    for position, value, kind in corruptions:  # flip a byte, drop one, insert one
        position %= len(stream)
        if kind == "x":
            stream[position] = value
        elif kind == "d":
            del stream[position]
        else:
            stream.insert(position, value)
    pipeline = SnifferPipeline()
    for index, start in enumerate(range(0, len(stream), chunk_size)):
        for measurement in pipeline.feed(bytes(stream[start:start + chunk_size]), host_times[index % len(host_times)]):
            assert math.isfinite(measurement.distance_diff_m) and math.isfinite(measurement.host_time_s)
    pipeline.health(0.0)


def test_health_lists_every_malformed_and_rejection_reason_whatever_arrived():
    quiet = SnifferPipeline().health(HOST_EPOCH_S)
    pipeline = SnifferPipeline()
    for size in (20, 30, 56):  # malformed TDoA2 packets, each of another length
        pipeline.feed(encode_frame(0, 1, 0xFF, encode_tdoa2(1, 1, 1, {})[:size]), HOST_EPOCH_S)
    health = pipeline.health(HOST_EPOCH_S)
    assert health.malformed.keys() == quiet.malformed.keys() == set(MalformedReason)
    assert health.rejections.keys() == quiet.rejections.keys() == set(Rejection)
    assert health.malformed[MalformedReason.TDOA2_LENGTH] == 3
    assert health.last_malformed.startswith("TDoA2 packet of 56 bytes")
