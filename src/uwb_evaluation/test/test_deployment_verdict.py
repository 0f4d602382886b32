"""When an emulated deployment's agent counts as measured on a machine that kept up: the
emulator's schedule, the filter's inputs, its odometry's lag."""

from __future__ import annotations

import numpy as np
import pytest

from uwb_evaluation.emulated_deployment import (
    MAX_EMULATOR_LATE_S,
    MAX_LATE_OUTPUT_SHARE,
    MAX_MISSED_INPUT_SHARE,
    AgentResult,
    EmulatorSchedule,
    InputsTaken,
    LongForecasts,
    OutputLag,
)

LAST_LINE = ("routes walked, {late:.3f} s behind schedule on average, at most 0.310 s; dropped {dropped} of 91234 "
             "samples more than 1 s late")


def schedule(late_s: float, dropped: int = 0) -> EmulatorSchedule:
    return EmulatorSchedule.parse("walking 5 route(s)\n" + LAST_LINE.format(late=late_s, dropped=dropped))


def test_the_last_line_gives_the_lateness_and_the_drops():
    assert schedule(0.012, 3) == EmulatorSchedule(0.012, 0.31, 3, 91234)


def test_an_emulator_on_its_schedule_is_not_behind():
    assert not schedule(0.5 * MAX_EMULATOR_LATE_S).behind


def test_an_emulator_late_on_average_is_behind_though_no_sample_was_dropped():
    """0.2 s late skewed the TDOA against the IMU stamps and doubled two agents' RMSE (2026-12-21)."""
    assert schedule(2.0 * MAX_EMULATOR_LATE_S).behind


def test_an_emulator_that_dropped_a_sample_is_behind():
    assert schedule(0.0, dropped=1).behind


def test_no_last_line_is_none():
    assert EmulatorSchedule.parse("walking 5 route(s)\n") is None


ON_TIME = OutputLag(median_s=0.004, p99_s=0.08, max_s=0.14, late_share=0.0, late_after_s=0.25)
ALL_TAKEN = InputsTaken(imu_sent=6000, imu_taken=6000, tdoa_taken=6500, tdoa_stale=0)


FEW_FORECASTS = LongForecasts(published=4000, beyond_lag=0, lag_s=0.25)


def agent(inputs: InputsTaken | None, lag: OutputLag = ON_TIME, forecasts: LongForecasts = FEW_FORECASTS
          ) -> AgentResult:
    return AgentResult("agent_0", "trajectory", judgement=None, output_lag=lag,
                       emulator=EmulatorSchedule(0.002, 0.05, 0, 79000), inputs=inputs, forecasts=forecasts)


def test_an_agent_whose_filter_took_every_input_in_time_kept_up():
    assert not agent(ALL_TAKEN).behind_real_time
    assert agent(ALL_TAKEN).machine_line().startswith("kept up: odometry 0.004 s late (median)")


def test_an_agent_whose_filter_lost_inputs_in_dds_fell_behind_though_its_odometry_was_fresh():
    """Seen on 2026-12-21: five filters 0.1 s behind (median) had lost a third of their IMU and TDOA."""
    lost = InputsTaken(imu_sent=6000, imu_taken=4167, tdoa_taken=2459, tdoa_stale=0)
    assert agent(lost).behind_real_time
    assert "eskf_node took 4167 of 6000 IMU samples and 2459 TDOA" in agent(lost).machine_line()


def test_a_few_inputs_too_late_for_the_history_are_tolerated_many_are_not():
    few = int(0.5 * MAX_MISSED_INPUT_SHARE * 12500)
    many = int(2.0 * MAX_MISSED_INPUT_SHARE * 12500)
    assert not agent(InputsTaken(6000, 6000, 6500, tdoa_stale=few)).behind_real_time
    assert agent(InputsTaken(6000, 6000, 6500, tdoa_stale=many)).behind_real_time


def test_an_agent_whose_filter_reported_no_counters_is_not_judged_as_kept_up():
    assert agent(None).behind_real_time
    assert "eskf_node reported no counters" in agent(None).machine_line()


def test_an_agent_whose_odometry_was_late_in_stretches_fell_behind_though_its_median_was_fresh():
    """Seen on 2026-12-21: median 0.08 s, p99 1.1 s; the late odometry was forecast from the IMU alone."""
    late = OutputLag(median_s=0.08, p99_s=1.1, max_s=1.4, late_share=2 * MAX_LATE_OUTPUT_SHARE, late_after_s=0.25)
    assert agent(ALL_TAKEN, late).behind_real_time
    assert "10% later than 0.25 s" in agent(ALL_TAKEN, late).machine_line()


def test_an_agent_with_a_few_late_outputs_kept_up():
    few = OutputLag(median_s=0.004, p99_s=0.3, max_s=0.5, late_share=0.5 * MAX_LATE_OUTPUT_SHARE, late_after_s=0.25)
    assert not agent(ALL_TAKEN, few).behind_real_time


def test_the_share_of_late_outputs_is_measured_against_the_nodes_limit():
    stamps_s = np.arange(100) * 0.01
    received_ns = (stamps_s + np.where(np.arange(100) < 7, 0.5, 0.01)) * 1e9
    lag = OutputLag.of(stamps_s, received_ns, late_after_s=0.25)
    assert lag.late_share == pytest.approx(0.07)
    assert lag.median_s == pytest.approx(0.01)


def test_an_agent_whose_odometry_was_fresh_but_forecast_far_past_its_fused_tdoa_fell_behind():
    """Its odometry on time, but the IMU's dead reckoning over a TDOA stream 0.3 s late: that
    RMSE is the forecasts', not the filter's."""
    far = LongForecasts(published=4000, beyond_lag=int(2 * MAX_LATE_OUTPUT_SHARE * 4000), lag_s=0.25)
    assert agent(ALL_TAKEN, forecasts=far).behind_real_time
    assert "10% of its odometry forecast more than 0.25 s past its fused TDOA" in agent(ALL_TAKEN,
                                                                                          forecasts=far).machine_line()


def test_an_agent_with_a_few_far_forecasts_kept_up():
    few = LongForecasts(published=4000, beyond_lag=int(0.5 * MAX_LATE_OUTPUT_SHARE * 4000), lag_s=0.25)
    assert not agent(ALL_TAKEN, forecasts=few).behind_real_time
