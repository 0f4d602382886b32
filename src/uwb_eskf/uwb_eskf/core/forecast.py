"""The odometry ahead of a lagging TDOA stream: the stamp-order state carried over the held IMU.

When the TDOA reach the estimator later than the IMU of the same time (a loaded machine
serves the driver's topic late), the runner holds the IMU samples after the newest TDOA
(`StampOrder`, up to `history_length_s`), so that each lagged TDOA is fused at its place in
stamp order and the samples after it are propagated from the corrected state: the replay's
estimate, whatever the delivery. The odometry must not wait for that: `Forecast` carries the
estimator's state, as it is now, over the samples it has not taken.

It does so without re-propagating them after every correction (robot_localization's rollback,
`smooth_lagged_data`, re-propagates; measured here, that cost two thirds of the node's own work
with TDOA 1 s late): `Forecast` integrates the held samples once, relative to a starting state
and without gravity (IMU preintegration, Forster et al., "On-Manifold Preintegration for
Real-Time Visual-Inertial Odometry", 2017), each sample's cumulative rotation, velocity and
position change in the starting body frame, and how the latter two change with the
accelerometer bias (exactly: linearly). The motion between any two samples follows from their
two cumulatives, and so the state at the newest sample from the estimator's state at whichever
sample it has reached, with its accelerometer offset (bias and rectification) now: a few dozen
multiplications, whatever the lag. The same steps as the filter's (`propagate_nominal`), so
the forecast equals the filter's propagation to rounding, but for the gyro bias of its start
(and the vibration: the one last measured): the runner starts a new one
(`ForecastRebuild`, a few samples per arriving sample, while the old one serves) once updates
have changed the estimator and the start is as old as the forecast reaches ahead.

Between two corrections the outputs' state is carried one sample at a time (`DeadReckoning`,
the filter's own step with its biases), so that an output costs what the filter's own does;
the runner takes it from the estimator again (`Forecast.state_from`) once updates have changed
the estimator. A forecast output carries the covariance as the estimator last propagated it.
"""

from __future__ import annotations

import math
from collections import deque
from typing import NamedTuple

from uwb_common.core.imu import GRAVITY_M_S2
from uwb_eskf.core.eskf import (
    ErrorStateKalmanFilter,
    propagate_nominal,
    quaternion_multiply,
    quaternion_to_matrix,
)
from uwb_eskf.core.measurements import ImuSample

Vector = tuple[float, float, float]


class Cumulative(NamedTuple):
    """The motion from the forecast's start to one sample, in the start's body frame, without
    gravity, with the start's biases; and how velocity and position change with the accelerometer
    bias (linearly and exactly: the rotations do not depend on it)."""
    time_s: float  # the sample's stamp
    quaternion: tuple[float, float, float, float]  # rotation, start body → this sample's body
    velocity_m_s: Vector
    position_m: Vector
    duration_s: float
    velocity_per_accel_bias_s: tuple[float, ...]  # ∂(velocity)/∂(b_a), 3×3 row-major, negated
    position_per_accel_bias_s2: tuple[float, ...]  # ∂(position)/∂(b_a), likewise


NO_MOTION = ((1.0, 0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), 0.0, (0.0,) * 9, (0.0,) * 9)


class ForecastState(NamedTuple):
    position_m: Vector
    velocity_m_s: Vector
    quaternion: tuple[float, float, float, float]


class Forecast:
    """The held samples' motion from a start (the estimator's state at its last sample), one
    `Cumulative` per sample; `state_from` any later state of the estimator."""

    def __init__(self, filt: ErrorStateKalmanFilter, time_s: float, imu_max_gap_s: float) -> None:
        """Starting from the filter's state at `time_s` (its last sample), with its biases now."""
        self._imu_max_gap_s = imu_max_gap_s
        self._accel_offset_m_s2 = tuple(filt.accel_offset_m_s2)
        self._gyro_bias_rad_s = tuple(filt.gyro_bias_rad_s)
        self._cumulatives = deque([Cumulative(time_s, *NO_MOTION)])
        self.started_s = time_s
        self.following = True  # False once a sample could not be followed (a time jump)

    @property
    def time_s(self) -> float:
        """The stamp of the last sample carried."""
        return self._cumulatives[-1].time_s

    def advance(self, sample: ImuSample) -> bool:
        """Carry the motion over one sample; False when it cannot be (a time jump: the estimator
        judges it once released), after which the forecast is no longer `following`."""
        last = self._cumulatives[-1]
        dt_s = step_s(last.time_s, sample, self._imu_max_gap_s) if self.following else None
        if dt_s is None:
            self.following = False
            return False
        if dt_s == 0.0:
            return True
        position, velocity = list(last.position_m), list(last.velocity_m_s)
        quaternion, rotation = propagate_nominal(position, velocity, last.quaternion, self._accel_offset_m_s2,
                                                 self._gyro_bias_rad_s, sample.accel_m_s2, sample.gyro_rad_s,
                                                 dt_s, 0.0)[:2]
        half_dt2 = 0.5 * dt_s * dt_s
        velocity_per_bias, position_per_bias = last.velocity_per_accel_bias_s, last.position_per_accel_bias_s2
        self._cumulatives.append(Cumulative(
            sample.time_s, quaternion, tuple(velocity), tuple(position), last.duration_s + dt_s,
            tuple([velocity_per_bias[k] + rotation[k] * dt_s for k in range(9)]),
            tuple([position_per_bias[k] + velocity_per_bias[k] * dt_s + rotation[k] * half_dt2 for k in range(9)])))
        return True

    def state_from(self, filt: ErrorStateKalmanFilter, state_time_s: float) -> ForecastState | None:
        """The state at the last sample carried, from the filter's at `state_time_s` (a sample
        the forecast has carried, or its start); None when it carried no sample of that stamp or
        stopped following. The samples before it are dropped: the filter never goes back."""
        if not self.following:
            return None
        cumulatives = self._cumulatives
        while len(cumulatives) > 1 and cumulatives[1].time_s <= state_time_s:
            cumulatives.popleft()
        here, last = cumulatives[0], cumulatives[-1]
        if here.time_s != state_time_s:
            return None
        # The motion from `here` to `last` with the filter's accelerometer offset now, in the
        # start's body frame, then in the world's.
        bias = filt.accel_offset_m_s2
        bias_change = [bias[k] - self._accel_offset_m_s2[k] for k in range(3)]
        here_v, here_p = _with_accel_bias(here, bias_change)
        last_v, last_p = _with_accel_bias(last, bias_change)
        hw, hx, hy, hz = here.quaternion
        relative = quaternion_multiply((hw, -hx, -hy, -hz), last.quaternion)
        duration_s = last.duration_s - here.duration_s
        dv = [last_v[k] - here_v[k] for k in range(3)]
        dp = [last_p[k] - here_p[k] - here_v[k] * duration_s for k in range(3)]
        world = quaternion_multiply(filt.quaternion, (hw, -hx, -hy, -hz))  # the start's body → world
        r00, r01, r02, r10, r11, r12, r20, r21, r22 = quaternion_to_matrix(*world)
        p, v = filt.position_m, filt.velocity_m_s
        fall_m = 0.5 * GRAVITY_M_S2 * duration_s * duration_s
        position = (p[0] + v[0] * duration_s + r00 * dp[0] + r01 * dp[1] + r02 * dp[2],
                    p[1] + v[1] * duration_s + r10 * dp[0] + r11 * dp[1] + r12 * dp[2],
                    p[2] + v[2] * duration_s + r20 * dp[0] + r21 * dp[1] + r22 * dp[2] - fall_m)
        velocity = (v[0] + r00 * dv[0] + r01 * dv[1] + r02 * dv[2],
                    v[1] + r10 * dv[0] + r11 * dv[1] + r12 * dv[2],
                    v[2] + r20 * dv[0] + r21 * dv[1] + r22 * dv[2] - GRAVITY_M_S2 * duration_s)
        return ForecastState(position, velocity, quaternion_multiply(filt.quaternion, relative))


class DeadReckoning:
    """The output's state between two forecasts from the estimator: a forecast's state carried on
    one sample at a time by the filter's own step, with the filter's biases (one step per
    output, so that an output costs what the filter's own does)."""

    def __init__(self, state: ForecastState, time_s: float, imu_max_gap_s: float) -> None:
        self.position_m = list(state.position_m)
        self.velocity_m_s = list(state.velocity_m_s)
        self.quaternion = state.quaternion
        self.time_s = time_s
        self._imu_max_gap_s = imu_max_gap_s

    def advance(self, sample: ImuSample, filt: ErrorStateKalmanFilter) -> bool:
        """Carry the state over one sample; False when it cannot be (a time jump)."""
        dt_s = step_s(self.time_s, sample, self._imu_max_gap_s)
        if dt_s is None:
            return False
        if dt_s > 0.0:
            self.quaternion = propagate_nominal(self.position_m, self.velocity_m_s, self.quaternion,
                                                filt.accel_offset_m_s2, filt.gyro_bias_rad_s, sample.accel_m_s2,
                                                sample.gyro_rad_s, dt_s)[0]
            self.time_s = sample.time_s
        return True


def step_s(last_time_s: float, sample: ImuSample, imu_max_gap_s: float) -> float | None:
    """The step (s) over `sample` after `last_time_s`: 0 for a sample the estimator's input gate
    would skip (not finite, not after the last), None past `imu_max_gap_s` (a time jump)."""
    dt_s = sample.time_s - last_time_s
    accel, gyro = sample.accel_m_s2, sample.gyro_rad_s
    if not math.isfinite(dt_s + accel[0] + accel[1] + accel[2] + gyro[0] + gyro[1] + gyro[2]) or dt_s <= 0.0:
        return 0.0
    return None if dt_s > imu_max_gap_s else dt_s


def _with_accel_bias(cumulative: Cumulative, bias_change: list[float]) -> tuple[list[float], list[float]]:
    """A cumulative's velocity and position with the accelerometer bias `bias_change` more."""
    a, b = cumulative.velocity_per_accel_bias_s, cumulative.position_per_accel_bias_s2
    v, p = cumulative.velocity_m_s, cumulative.position_m
    x, y, z = bias_change
    return ([v[k] - a[3 * k] * x - a[3 * k + 1] * y - a[3 * k + 2] * z for k in range(3)],
            [p[k] - b[3 * k] * x - b[3 * k + 1] * y - b[3 * k + 2] * z for k in range(3)])


class ForecastRebuild:
    """A forecast started from the estimator, carried over `samples` (the IMU it has not taken,
    then those that arrive meanwhile) `budget` samples at a time."""

    def __init__(self, forecast: Forecast, samples: list[ImuSample]) -> None:
        self.forecast = forecast
        self._samples = samples
        self._next = 0

    def add(self, sample: ImuSample) -> None:
        """A sample that arrived after the rebuild started."""
        self._samples.append(sample)

    def step(self, budget: float) -> bool:
        """Carry the forecast over up to `budget` more samples (math.inf: all); True once it has them all."""
        end = int(min(self._next + budget, len(self._samples)))
        for sample in self._samples[self._next:end]:
            self.forecast.advance(sample)
        self._next = end
        return end == len(self._samples)
