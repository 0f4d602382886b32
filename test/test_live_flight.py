"""System test: a UTIL flight through the live graph (installed `play` → `eskf_node` → `record`
over DDS on loopback), judged, equals the offline estimator fed the same messages."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from uwb_bag.reader import UTIL_LAYOUT, Flight, read_flight
from uwb_common.core.anchors import load_anchors
from uwb_eskf.core.estimator import UwbImuEstimator
from uwb_eskf.offline import load_config, run_estimator
from uwb_evaluation.core.judgement import BoundSetup, Track, judge_run, measured_pairs
from uwb_evaluation.live_flight import (
    BOUND_LABEL,
    GROUP,
    PLAYBACK_HISTORY_S,
    judge_live_flight,
    run_live_flight,
)
from uwb_placement.core.environment import load_environment

FLIGHT = "0426-traj5"  # TDoA3
PLAYED_S = 20.0  # take-off at ≈ 6 s: a motion span of ≈ 11 s
PUBLISH_RATE_HZ = 420.0  # config/eskf.yaml


def played_part(flight: Flight, duration_s: float) -> Flight:
    """What `play --duration` publishes: every message logged in the first `duration_s`."""
    start_ns = min(flight.imu_arrival_ns[0], flight.tdoa_arrival_ns[0], flight.truth_arrival_ns[0])
    stop_ns = start_ns + round(duration_s * 1e9)
    imu, tdoa, truth = (arrival < stop_ns for arrival in (flight.imu_arrival_ns, flight.tdoa_arrival_ns,
                                                           flight.truth_arrival_ns))
    return Flight(flight.imu[imu], flight.tdoa[tdoa], flight.truth[truth], flight.imu_arrival_ns[imu],
                  flight.tdoa_arrival_ns[tdoa], flight.truth_arrival_ns[truth])


@pytest.mark.slow
def test_a_flight_through_the_live_graph_is_judged_as_its_offline_replay(tmp_path, util_data_dir, config_dir):
    anchors_file = util_data_dir / "anchors_0426.yaml"
    anchors = load_anchors(anchors_file)
    config = dataclasses.replace(load_config(config_dir / "eskf.yaml"), history_length_s=PLAYBACK_HISTORY_S)
    environment = load_environment(config_dir / "environments" / "util_arena.yaml")
    recording = run_live_flight(util_data_dir / f"{FLIGHT}.bag", anchors_file, config_dir / "eskf.yaml",
                                tmp_path, "live_test", duration_s=PLAYED_S)
    live = judge_live_flight(FLIGHT, recording, anchors, environment, config.tdoa_std_m)

    played = played_part(read_flight([util_data_dir / f"{FLIGHT}.bag"], UTIL_LAYOUT), PLAYED_S)
    estimator = UwbImuEstimator(config, anchors)
    trajectory, _, _ = run_estimator(played, estimator, PUBLISH_RATE_HZ)
    # The node's stamp-order history still holds the IMU samples after the last TDOA (none came to
    # release them); the replay processed them at the recording's end.
    last_tdoa_s = played.tdoa[-1, 0]
    released = trajectory.time_s <= last_tdoa_s
    estimate = Track(trajectory.time_s[released], trajectory.state[released, :3])
    bound = BoundSetup(environment, anchors, measured_pairs(played.tdoa, anchors), config.tdoa_std_m, BOUND_LABEL)
    offline = judge_run(FLIGHT, GROUP, estimate, Track.from_rows(played.truth), live.span_s, bound, played.tdoa,
                        estimator.counters.tdoa_rejected, [dataclasses.asdict(event) for event in estimator.recoveries])

    # Nothing lost on the way: the node received every sample played, the recorder every output.
    assert recording.node_counters["imu"] == len(played.imu)
    assert recording.node_counters["tdoa"] == len(played.tdoa) == len(recording.tdoa)
    assert len(recording.estimate.time_s) == recording.node_counters["odometry"] == len(estimate.time_s)
    # One estimator fed the same messages in the same order: the same numbers, to rounding
    # (the recorded stamps pass through float seconds → sec/nanosec → float seconds).
    np.testing.assert_allclose(recording.estimate.time_s, estimate.time_s, rtol=0, atol=1e-9)
    np.testing.assert_allclose(recording.estimate.position_m, estimate.position_m, rtol=0, atol=1e-9)
    live_summary, offline_summary = live.summary(), offline.summary()
    assert live_summary["n_estimates_scored"] > 0.9 * PUBLISH_RATE_HZ * (live.span_s[1] - live.span_s[0])
    assert live_summary["bound_pairs"] == offline_summary["bound_pairs"] and len(live.bound.pairs) > 8
    for key in ("rmse_m", "p95_error_m", "bound_rms_m", "rmse_to_bound_ratio", "tdoa_residual_median_m"):
        assert live_summary[key] == pytest.approx(offline_summary[key], rel=1e-9), key
    for key in ("n_tdoa", "n_tdoa_rejected", "recoveries"):
        assert live_summary[key] == offline_summary[key], key
    assert 0 < live_summary["bound_rms_m"] < live_summary["rmse_m"]  # real data stays above the LOS bound
