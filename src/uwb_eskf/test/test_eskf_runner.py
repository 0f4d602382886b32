"""One measurement path: outputs due on a grid at the output rate, never changing the estimate;
stamp order within the history, with the odometry forecast or waiting."""

import copy
import dataclasses
from collections import deque

import numpy as np
import pytest

from uwb_common.simulation.flight import FlightPlan
from uwb_eskf.core import forecast
from uwb_eskf.core.eskf import propagate_nominal
from uwb_eskf.core.estimator import Phase, UwbImuEstimator
from uwb_eskf.core.measurements import ImuSample, TdoaMeasurement, in_arrival_order
from uwb_eskf.core.runner import BACKLOG_PER_SAMPLE, FORECAST_STEPS_PER_SAMPLE, MeasurementRunner

PLAN = FlightPlan(duration_s=6.0, hold_s=1.0)


def outputs_in(steps) -> list:
    return [output for step in steps for output in step.outputs]


def innovations_in(steps) -> list:
    return [innovation for step in steps for innovation in step.innovations]


def outputs_of(config, anchors, flight, rate_hz):
    runner = MeasurementRunner(UwbImuEstimator(config, anchors), rate_hz)
    return outputs_in(runner.run(in_arrival_order(flight.imu, flight.tdoa)))


def with_jitter(flight, rate_hz, jitter_s, seed=0):
    """The flight's IMU resampled to `rate_hz` stamps with uniform stamp jitter (rows reused)."""
    rng = np.random.default_rng(seed)
    stamps = np.arange(flight.imu[0, 0], flight.imu[-1, 0], 1.0 / rate_hz)
    rows = flight.imu[np.clip(np.searchsorted(flight.imu[:, 0], stamps), 0, len(flight.imu) - 1)].copy()
    rows[:, 0] = stamps + rng.uniform(-jitter_s, jitter_s, len(stamps))
    return dataclasses.replace(flight, imu=rows)


def test_the_estimate_does_not_depend_on_the_output_rate(config, anchors, simulate):
    flight = simulate(41, plan=PLAN)
    every_sample = {o.time_s: o for o in outputs_of(config, anchors, flight, 1e9)}
    at_50_hz = outputs_of(config, anchors, flight, 50.0)
    assert len(at_50_hz) < len(every_sample) / 3
    for output in at_50_hz:
        assert output.state == every_sample[output.time_s].state
        assert np.array_equal(output.covariance, every_sample[output.time_s].covariance)


def test_an_imu_at_the_output_rate_gives_an_output_after_every_sample_despite_jitter(config, anchors, simulate):
    flight = with_jitter(simulate(42, plan=PLAN), 420.0, 0.0004)
    runner = MeasurementRunner(UwbImuEstimator(config, anchors), 420.0, forecast=True)
    outputs = tracked = 0
    for measurement in in_arrival_order(flight.imu, flight.tdoa):
        released = runner.add(measurement).outputs
        if isinstance(measurement, ImuSample) and runner.estimator.phase is Phase.TRACKING:
            tracked += 1
            outputs += len(released)
        assert not runner.work_off_backlog().outputs  # its samples had their outputs
    assert tracked > 1000 and outputs == tracked


def test_a_faster_imu_gives_the_output_rate_on_average_with_small_gaps(config, anchors, simulate):
    flight = with_jitter(simulate(43, plan=PLAN), 1000.0, 0.0)
    stamps = np.array([o.time_s for o in outputs_of(config, anchors, flight, 420.0)])
    gaps = np.diff(stamps)
    assert (len(stamps) - 1) / (stamps[-1] - stamps[0]) == pytest.approx(420.0, rel=0.01)
    assert gaps.max() <= 0.0031


def test_outputs_stop_while_the_estimator_is_not_tracking(config, anchors, simulate):
    flight = simulate(44, plan=PLAN)
    runner = MeasurementRunner(UwbImuEstimator(config, anchors), 100.0)
    measurements = in_arrival_order(flight.imu, flight.tdoa)
    half = len(measurements) // 2
    assert any(runner.add(m).outputs for m in measurements[:half])
    runner.estimator.reset("test")
    assert not any(runner.add(m).outputs for m in measurements[half:half + 50])


def delivered_late(measurements, kind, delay_s):
    """The measurements as a node would take them with every one of `kind` delivered `delay_s` late."""
    return sorted(measurements, key=lambda m: m.time_s + (delay_s if isinstance(m, kind) else 0.0))


def test_without_a_history_a_tdoa_arriving_after_the_imu_moved_on_is_fused_with_its_lag(config, anchors, simulate):
    """Arrival order: each TDOA delivered after the IMU samples of the next 3 ms."""
    flight = simulate(45, plan=PLAN)
    config = dataclasses.replace(config, history_length_s=0.0)
    in_order = outputs_of(config, anchors, flight, 100.0)
    runner = MeasurementRunner(UwbImuEstimator(config, anchors), 100.0)
    live = {o.time_s: o.position_m for o in outputs_in(runner.run(
        delivered_late(in_arrival_order(flight.imu, flight.tdoa), TdoaMeasurement, 0.003)))}
    assert runner.estimator.counters.tdoa_stale == 0
    assert runner.counters().out_of_stamp_order > 0
    differences = [np.linalg.norm(np.subtract(o.position_m, live[o.time_s])) for o in in_order if o.time_s in live]
    assert len(differences) > 0.9 * len(in_order)
    assert 0.0 < np.sqrt(np.mean(np.square(differences))) < 0.01


@pytest.mark.parametrize("late", [TdoaMeasurement, ImuSample])
def test_within_the_history_the_estimate_is_the_in_order_one_whichever_stream_is_late(config, anchors,
                                                                                             simulate, late):
    flight = simulate(46, plan=PLAN)
    windowed = dataclasses.replace(config, history_length_s=0.03)
    in_order = outputs_of(windowed, anchors, flight, 100.0)
    runner = MeasurementRunner(UwbImuEstimator(windowed, anchors), 100.0)
    delivered = outputs_in(runner.run(delivered_late(in_arrival_order(flight.imu, flight.tdoa), late, 0.02)))
    assert runner.counters().out_of_stamp_order == 0
    assert [o.time_s for o in delivered] == [o.time_s for o in in_order]
    assert all(a.state == b.state for a, b in zip(delivered, in_order, strict=True))


def test_flushing_the_history_outputs_the_samples_it_held(config, anchors, simulate):
    """The last second without TDOA: the IMU stream alone, held for the window, then flushed."""
    flight = simulate(47, plan=PLAN)
    window_s = 0.4975  # between two 200 Hz stamps
    runner = MeasurementRunner(UwbImuEstimator(dataclasses.replace(config, history_length_s=window_s), anchors), 1e9)
    last_tdoa_s = flight.imu[-1, 0] - 1.0
    measurements = [m for m in in_arrival_order(flight.imu, flight.tdoa)
                    if isinstance(m, ImuSample) or m.time_s < last_tdoa_s]
    outputs = [output for m in measurements for output in runner.add(m).outputs]
    held = runner.flush().outputs
    within_window = flight.imu[flight.imu[:, 0] > flight.imu[-1, 0] - window_s, 0]
    assert [o.time_s for o in held] == within_window.tolist()
    assert outputs[-1].time_s < held[0].time_s


@dataclasses.dataclass
class LiveRun:
    """A live node's runner after `forecast_run`."""

    outputs: list  # (the measurement count when it came, output)
    runner: MeasurementRunner
    innovations: list  # every update its steps carried


def forecast_run(config, anchors, measurements, rate_hz=420.0) -> LiveRun:
    runner = MeasurementRunner(UwbImuEstimator(config, anchors), rate_hz, forecast=True)
    run = LiveRun([], runner, [])
    for index, measurement in enumerate(measurements):
        for step in (runner.add(measurement), runner.work_off_backlog()):
            run.outputs.extend((index, output) for output in step.outputs)
            run.innovations.extend(step.innovations)
    return run


def stamp_order_innovations(config, anchors, flight):
    return innovations_in(MeasurementRunner(UwbImuEstimator(config, anchors), 420.0).run(
        in_arrival_order(flight.imu, flight.tdoa)))


def test_with_a_forecast_a_lagging_tdoa_stream_delays_no_output(config, anchors, simulate):
    """TDOA delivered 0.3 s late: each IMU sample still gets its output as it arrives."""
    flight = simulate(48, plan=PLAN)
    on_time = forecast_run(config, anchors, in_arrival_order(flight.imu, flight.tdoa)).outputs
    late = delivered_late(in_arrival_order(flight.imu, flight.tdoa), TdoaMeasurement, 0.3)
    delivered = forecast_run(config, anchors, late).outputs
    arrived_imu = {}  # IMU stamp -> how many measurements had arrived with it
    for index, measurement in enumerate(late):
        if isinstance(measurement, ImuSample):
            arrived_imu[measurement.time_s] = index
    tracked = [output.time_s for _, output in on_time if output.time_s > on_time[0][1].time_s + 0.5]
    assert set(tracked) <= {output.time_s for _, output in delivered}
    assert all(index == arrived_imu[output.time_s] for index, output in delivered)


def test_each_output_says_how_far_past_the_fused_tdoa_it_was_forecast(config, anchors, simulate):
    """TDOA 0.3 s late: the outputs are forecast over the IMU held for them, 0.3 s and the few
    samples before the next TDOA; on time over those few alone (up to 15 ms here)."""
    flight = simulate(48, plan=PLAN)
    on_time = forecast_run(config, anchors, in_arrival_order(flight.imu, flight.tdoa)).outputs
    late = forecast_run(config, anchors,
                        delivered_late(in_arrival_order(flight.imu, flight.tdoa), TdoaMeasurement, 0.3)).outputs
    assert max(output.forecast_s for _, output in on_time) < 0.05
    steady = [output.forecast_s for _, output in late if output.time_s > late[0][1].time_s + 0.5]
    assert 0.3 <= np.median(steady) < 0.35


def test_with_a_forecast_the_estimate_is_the_stamp_order_one_at_every_tdoa(config, anchors, simulate):
    """Every update of the late stream is made on the replay's state: equal innovations."""
    flight = simulate(49, plan=PLAN)
    late = delivered_late(in_arrival_order(flight.imu, flight.tdoa), TdoaMeasurement, 0.3)
    run = forecast_run(config, anchors, late)
    run.innovations.extend(run.runner.flush().innovations)
    assert run.runner.estimator.counters.tdoa_stale == 0
    assert run.innovations == stamp_order_innovations(config, anchors, flight)


def test_a_node_behind_adding_imu_ahead_of_waiting_tdoa_while_it_may_keeps_the_stamp_order(config, anchors,
                                                                                            simulate):
    """A node that fell a whole flight behind, its TDOA 0.3 s late: every measurement waits when it
    takes the first. It adds IMU samples first while `may_add_imu_ahead`, TDOA otherwise, as
    eskf_node does: none is stale, and every update is the stamp-order one (IMU first regardless:
    the TDOA beyond the history would be stale)."""
    flight = simulate(49, plan=PLAN)
    late = delivered_late(in_arrival_order(flight.imu, flight.tdoa), TdoaMeasurement, 0.3)
    waiting = {kind: deque(m for m in late if type(m) is kind) for kind in (ImuSample, TdoaMeasurement)}
    runner = MeasurementRunner(UwbImuEstimator(config, anchors), 420.0, forecast=True)
    steps = []
    while waiting[ImuSample] or waiting[TdoaMeasurement]:
        imu_first = waiting[ImuSample] and (runner.may_add_imu_ahead() or not waiting[TdoaMeasurement])
        steps.append(runner.add(waiting[ImuSample if imu_first else TdoaMeasurement].popleft()))
        steps.append(runner.work_off_backlog())
    steps.append(runner.flush())
    assert runner.estimator.counters.tdoa_stale == 0
    assert innovations_in(steps) == stamp_order_innovations(config, anchors, flight)


def test_with_a_forecast_the_outputs_after_a_stall_are_the_stamp_order_ones_again(config, anchors, simulate):
    """The TDOA stream stalls for 0.5 s, then delivers its backlog: the outputs during the stall
    are the IMU's forecast, and once the backlog is worked off (0.15 s of 200 Hz IMU samples at
    BACKLOG_PER_SAMPLE) the estimate is the replay's to the bit."""
    flight = simulate(50, plan=PLAN)
    stall_s = (3.0, 3.5)
    in_order = in_arrival_order(flight.imu, flight.tdoa)
    late = sorted(in_order, key=lambda m: max(m.time_s, stall_s[1]) if isinstance(m, TdoaMeasurement)
                  and stall_s[0] <= m.time_s < stall_s[1] else m.time_s)
    delivered = {output.time_s: output for _, output in forecast_run(config, anchors, late).outputs}
    replayed = {output.time_s: output for _, output in forecast_run(config, anchors, in_order).outputs}
    during = [t for t in replayed if stall_s[0] + 0.05 < t < stall_s[1]]
    after = [t for t in replayed if t > stall_s[1] + 0.2]
    assert during and after
    assert all(delivered[t].state == replayed[t].state for t in after)
    assert any(delivered[t].position_m != replayed[t].position_m for t in during)
    errors_m = [np.linalg.norm(np.subtract(delivered[t].position_m, replayed[t].position_m)) for t in during]
    assert max(errors_m) < 0.1


def test_with_a_forecast_outputs_go_on_after_the_stamps_jump_back(config, anchors, simulate):
    """A looped recording: the second lap is tracked and output like the first."""
    flight = simulate(52, plan=PLAN)
    lap = in_arrival_order(flight.imu, flight.tdoa)
    run = forecast_run(config, anchors, lap + lap)
    first_lap = [output for index, output in run.outputs if index < len(lap)]
    second_lap = [output for index, output in run.outputs if index >= len(lap)]
    assert run.runner.estimator.counters.imu_time_jumps == 1
    assert len(second_lap) > 0.8 * len(first_lap) > 0


def test_with_a_forecast_a_late_burst_is_worked_off_a_few_measurements_per_imu_sample(config, anchors, simulate):
    """0.5 s of TDOA delivered at once: the estimator never takes more than BACKLOG_PER_SAMPLE
    measurements per arrival, and ends with the stamp-order updates all the same."""
    flight = simulate(53, plan=PLAN)
    in_order = in_arrival_order(flight.imu, flight.tdoa)
    late = sorted(in_order, key=lambda m: 3.5 if isinstance(m, TdoaMeasurement) and 3.0 <= m.time_s < 3.5
                  else m.time_s)
    runner = MeasurementRunner(UwbImuEstimator(config, anchors), 420.0, forecast=True)
    counters, taken, steps = runner.estimator.counters, [], []
    for measurement in late:
        before = counters.imu + counters.tdoa
        steps.append(runner.add(measurement))
        steps.append(runner.work_off_backlog())
        taken.append(counters.imu + counters.tdoa - before)
    steps.append(runner.flush())
    assert max(taken) == BACKLOG_PER_SAMPLE
    assert innovations_in(steps) == stamp_order_innovations(config, anchors, flight)


def test_with_a_forecast_what_the_backlog_holds_when_the_imu_stops_is_fused_at_once(config, anchors, simulate):
    """TDOA 0.3 s late: those delivered after the last IMU sample wait in the backlog for a
    share that no sample comes to take; worked off whole, they make the stamp-order updates."""
    flight = simulate(54, plan=PLAN)
    run = forecast_run(config, anchors,
                       delivered_late(in_arrival_order(flight.imu, flight.tdoa), TdoaMeasurement, 0.3))
    made = len(run.innovations)
    run.innovations.extend(run.runner.work_off_whole_backlog().innovations)
    replayed = [i for i in stamp_order_innovations(config, anchors, flight) if i.time_s <= flight.imu[-1, 0]]
    assert len(replayed) > made + 20
    assert run.innovations == replayed


def test_with_a_forecast_the_backlogs_updates_wait_until_the_samples_output_is_returned(
        config, anchors, simulate):
    flight = simulate(53, plan=PLAN)
    late = delivered_late(in_arrival_order(flight.imu, flight.tdoa), TdoaMeasurement, 0.3)
    runner = MeasurementRunner(UwbImuEstimator(config, anchors), 420.0, forecast=True)
    counters, deferred = runner.estimator.counters, 0
    for measurement in late:
        before = counters.imu + counters.tdoa
        outputs = runner.add(measurement).outputs
        if outputs and counters.imu + counters.tdoa == before:  # a forecast output, nothing taken yet
            assert not runner.work_off_backlog().outputs
            deferred += counters.imu + counters.tdoa > before
        else:
            runner.work_off_backlog()
    assert deferred > 500


def test_with_a_forecast_a_lagging_streams_new_forecast_is_built_after_the_samples_output(
        config, anchors, simulate, monkeypatch):
    """TDOA 0.3 s late: `add` takes one step to the sample's output; the serving forecast's step
    over it and the new forecast's steps wait for `work_off_backlog` (bar the first forecast,
    built at once)."""
    steps = []
    monkeypatch.setattr(forecast, "propagate_nominal", lambda *args: steps.append(1) or propagate_nominal(*args))
    flight = simulate(55, plan=PLAN)
    runner = MeasurementRunner(UwbImuEstimator(config, anchors), 420.0, forecast=True)
    in_add, in_work_off = [], []
    for measurement in delivered_late(in_arrival_order(flight.imu, flight.tdoa), TdoaMeasurement, 0.3):
        steps.clear()
        runner.add(measurement)
        in_add.append(len(steps))
        steps.clear()
        runner.work_off_backlog()
        in_work_off.append(len(steps))
    assert sum(count > 1 for count in in_add) <= 2
    assert max(in_work_off) == 1 + FORECAST_STEPS_PER_SAMPLE


def test_with_a_forecast_a_lagging_stream_costs_about_three_steps_per_sample_whatever_its_lag(
        config, anchors, simulate, monkeypatch):
    """TDOA 0.3 s late (60 held samples of the 200 Hz IMU): one step to each output, one to carry
    the forecast over the sample, and restarts about once per 0.3 s (not after every update:
    until 2026-12-21, nine steps per sample here)."""
    steps = []
    monkeypatch.setattr(forecast, "propagate_nominal", lambda *args: steps.append(1) or propagate_nominal(*args))
    flight = simulate(55, plan=PLAN)
    outputs = forecast_run(config, anchors, delivered_late(in_arrival_order(flight.imu, flight.tdoa),
                                                           TdoaMeasurement, 0.3)).outputs
    assert len(outputs) > 900
    assert len(steps) < 3.5 * len(flight.imu)


def test_with_a_forecast_each_output_is_the_estimators_state_now_carried_over_the_held_samples(
        config, anchors, simulate):
    """TDOA 0.3 s late, tracking converged: every output is the estimator's state when it was
    made, propagated by the filter itself over the samples it had not taken, to 0.2 mm and
    2 mm/s: the gyro bias is that of the forecast's start, up to 0.6 s old (0.06 mm, 0.6 mm/s
    here; until 2026-12-21 a forecast followed the updates once per 0.03 s: 2 cm off here)."""
    flight = simulate(57, plan=PLAN)
    runner = MeasurementRunner(UwbImuEstimator(config, anchors), 420.0, forecast=True)
    checked = 0
    for measurement in delivered_late(in_arrival_order(flight.imu, flight.tdoa), TdoaMeasurement, 0.3):
        estimator = runner.estimator
        before = copy.deepcopy(estimator.filter), estimator.time_s, list(runner._not_taken())
        outputs = runner.add(measurement).outputs
        if outputs and outputs[0].forecast_s > 0.25 and outputs[0].time_s > 2.0:
            filt, time_s, not_taken = before
            for sample in [m for m in not_taken if type(m) is ImuSample] + [measurement]:
                filt.predict(sample.accel_m_s2, sample.gyro_rad_s, sample.time_s - time_s)
                time_s = sample.time_s
            assert np.allclose(outputs[0].position_m, filt.position_m, rtol=0, atol=2e-4)
            assert np.allclose(outputs[0].velocity_m_s, filt.velocity_m_s, rtol=0, atol=2e-3)
            checked += 1
        runner.work_off_backlog()
    assert checked > 500


def test_with_a_forecast_samples_output_one_after_another_get_each_their_share_at_once(config, anchors, simulate):
    """A node outputs the samples queued in its subscription first: one `work_off_backlog`
    afterwards takes the backlog share of each (BACKLOG_PER_SAMPLE per sample)."""
    flight = simulate(56, plan=PLAN)
    late = sorted(in_arrival_order(flight.imu, flight.tdoa),
                  key=lambda m: 3.5 if isinstance(m, TdoaMeasurement) and 3.0 <= m.time_s < 3.5 else m.time_s)
    burst_end = max(k for k, m in enumerate(late) if isinstance(m, TdoaMeasurement) and 3.0 <= m.time_s < 3.5)
    runner = MeasurementRunner(UwbImuEstimator(config, anchors), 420.0, forecast=True)
    for measurement in late[:burst_end + 1]:  # 0.5 s of TDOA at once: a backlog of ~200
        runner.add(measurement)
        runner.work_off_backlog()
    queue = late[burst_end + 1:]
    fifth_imu = [k for k, m in enumerate(queue) if isinstance(m, ImuSample)][4]
    for measurement in queue[:fifth_imu + 1]:
        runner.add(measurement)
    counters = runner.estimator.counters
    before = counters.imu + counters.tdoa
    runner.work_off_backlog()
    assert counters.imu + counters.tdoa - before == 5 * BACKLOG_PER_SAMPLE


def test_a_tdoa_later_than_the_history_is_counted_stale(config, anchors, simulate):
    flight = simulate(51, plan=PLAN)
    config = dataclasses.replace(config, history_length_s=0.1)
    runner = forecast_run(config, anchors,
                          delivered_late(in_arrival_order(flight.imu, flight.tdoa), TdoaMeasurement, 0.3)).runner
    assert runner.estimator.counters.tdoa_stale > 0.9 * len(flight.tdoa)


def test_the_output_rate_must_be_positive(config, anchors):
    with pytest.raises(ValueError, match="output rate must be a finite number > 0 Hz"):
        MeasurementRunner(UwbImuEstimator(config, anchors), 0.0)
