"""A pedestrian carrying the handheld along a route of waypoints, and the IMU that implies.

The walker stands still for `hold_s` (the filter levels on a still IMU and starts from
multilateration fixes first), then walks the polyline: the speed rises and falls as a C²
quintic, corners are rounded by smoothing the polyline with a Gaussian along its length
(closed form, C∞, and the walker slows in them), the heading follows the path, and the hand
bounces with the gait (vertical, at the step frequency) and sways (sideways, at half of it),
both growing with the speed. Every quantity is a smooth function of time, so
`uwb_common.simulation.imu_synthesis` gives the exact IMU of the motion.

Routes come from an environment's sample sets of kind `trajectory`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.special import ndtr

from uwb_common.core.imu import ImuNoise
from uwb_common.simulation.imu_synthesis import Motion, SynthesisedImu, sample_motion, synthesise_imu
from uwb_placement.core.environment import Environment, EnvironmentFileError
from uwb_placement.core.samples import TrajectorySamples

# A hairpin stops the walker with no heading to turn through: such a route needs a loop.
MAX_TURN_RAD = math.radians(135.0)
MIN_TANGENT = 0.3  # nor may the rounded corners of close turns slow the walker below 30% of the speed
ROUTE_CHECK_SPACING_M = 0.1  # the rounded route is checked to stay in free space this finely
# The handheld's LSM9DS1: white noise as config/lps_driver.yaml's per-sample std (0.02 m/s²,
# 0.002 rad/s) at its 476 Hz; bias random walks of a consumer MEMS part (chosen).
HANDHELD_IMU_NOISE = ImuNoise(accel_noise_density=0.02 / math.sqrt(476.0),
                              gyro_noise_density=0.002 / math.sqrt(476.0),
                              accel_bias_random_walk=1e-4, gyro_bias_random_walk=1e-5)


@dataclass(frozen=True)
class Gait:
    speed_m_s: float = 1.2
    ramp_s: float = 1.5  # speeding up from still, and slowing down to it
    corner_smoothing_m: float = 0.5  # std of the Gaussian the polyline is smoothed with
    step_frequency_hz: float = 2.0
    bounce_m: float = 0.03  # vertical amplitude at full speed
    sway_m: float = 0.02  # sideways amplitude at full speed
    tilt_rad: float = 0.03  # roll/pitch wobble of the hand at full speed


class PedestrianRoute:
    """The handheld's IMU (body) position and attitude along `waypoints_m` at any time (arrays)."""

    def __init__(self, waypoints_m: np.ndarray, hold_s: float, gait: Gait = Gait()) -> None:
        waypoints = np.asarray(waypoints_m, float).reshape(-1, 3)
        legs = np.diff(waypoints, axis=0)
        lengths = np.linalg.norm(legs, axis=1)
        keep = lengths > 1e-9  # a repeated waypoint is no leg
        legs, lengths = legs[keep], lengths[keep]
        if not len(legs):
            raise ValueError("a route needs two different waypoints")
        if hold_s < 0 or gait.speed_m_s <= 0 or gait.ramp_s <= 0 or gait.corner_smoothing_m <= 0:
            raise ValueError("a route needs hold_s ≥ 0 and a positive speed, ramp and corner smoothing")
        self._directions = legs / lengths[:, None]
        turns = np.arccos(np.clip(np.sum(self._directions[1:] * self._directions[:-1], axis=1), -1.0, 1.0))
        if np.any(turns > MAX_TURN_RAD):
            k = int(np.argmax(turns))
            raise ValueError(f"the route turns {math.degrees(turns[k]):.0f}° at waypoint {k + 1} (at most "
                             f"{math.degrees(MAX_TURN_RAD):.0f}°: walk a loop to come back)")
        self._start_m = waypoints[0]
        self._corner_at_m = np.cumsum(lengths)[:-1]
        self.length_m = float(lengths.sum())
        self.hold_s = hold_s
        self.gait = gait
        self.duration_s = hold_s + self.length_m / gait.speed_m_s + gait.ramp_s  # standing still again
        _, tangent = self.path(np.arange(0.0, self.length_m, ROUTE_CHECK_SPACING_M))
        if np.linalg.norm(tangent, axis=1).min() < MIN_TANGENT:
            raise ValueError("the route's turns follow too closely: the rounded path nearly stops (space them out)")

    # ---- along the path ----------------------------------------------------------------------
    def distance_m(self, time_s: np.ndarray) -> np.ndarray:
        """Distance walked along the polyline: ∫ speed, speed = v·(rise − fall), C² quintic steps."""
        ramp_s = self.gait.ramp_s
        rise = _integrated_smoothstep((time_s - self.hold_s) / ramp_s)
        fall = _integrated_smoothstep((time_s - self.duration_s + ramp_s) / ramp_s)
        return self.gait.speed_m_s * ramp_s * (rise - fall)

    def _speed_share(self, time_s: np.ndarray) -> np.ndarray:
        """Speed over cruising speed, 0..1 (what the gait's amplitudes grow with)."""
        ramp_s = self.gait.ramp_s
        return (_smoothstep((time_s - self.hold_s) / ramp_s)
                - _smoothstep((time_s - self.duration_s + ramp_s) / ramp_s))

    def path(self, distance_m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The smoothed polyline and its tangent at `distance_m` (n,): (n, 3) each.

        The polyline is start + d₀·s + Σ (d_k − d_{k−1})·ramp(s − s_k); smoothing a ramp with
        a Gaussian of std σ gives x·Φ(x/σ) + σ·φ(x/σ), whose slope is Φ(x/σ).
        """
        sigma = self.gait.corner_smoothing_m
        offset = (distance_m[:, None] - self._corner_at_m[None]) / sigma  # (n, corners)
        turns = np.diff(self._directions, axis=0)  # (corners, 3)
        density = np.exp(-0.5 * offset ** 2) / math.sqrt(2 * math.pi)
        ramps = sigma * (offset * ndtr(offset) + density)
        position = self._start_m + distance_m[:, None] * self._directions[0] + ramps @ turns
        tangent = self._directions[0] + ndtr(offset) @ turns
        return position, tangent

    # ---- the body ----------------------------------------------------------------------------
    def position_m(self, time_s: np.ndarray) -> np.ndarray:
        """(n, 3) IMU positions at `time_s` (n,)."""
        time_s = np.asarray(time_s, float)
        path, tangent = self.path(self.distance_m(time_s))
        share = self._speed_share(time_s)
        phase = 2 * math.pi * self.gait.step_frequency_hz * np.maximum(time_s - self.hold_s, 0.0)
        heading = np.arctan2(tangent[:, 1], tangent[:, 0])
        left = np.column_stack([-np.sin(heading), np.cos(heading), np.zeros_like(heading)])
        bounce = self.gait.bounce_m * share * np.sin(phase)
        sway = self.gait.sway_m * share * np.sin(0.5 * phase)
        return path + sway[:, None] * left + bounce[:, None] * np.array([0.0, 0.0, 1.0])

    def euler_rad(self, time_s: np.ndarray) -> np.ndarray:
        """(n, 3) roll, pitch, yaw (ZYX, body→world): heading along the path, the hand's wobble."""
        time_s = np.asarray(time_s, float)
        _, tangent = self.path(self.distance_m(time_s))
        share = self._speed_share(time_s)
        phase = 2 * math.pi * self.gait.step_frequency_hz * np.maximum(time_s - self.hold_s, 0.0)
        wobble = self.gait.tilt_rad * share
        return np.column_stack([wobble * np.sin(0.5 * phase), wobble * np.sin(phase),
                                np.arctan2(tangent[:, 1], tangent[:, 0])])

    def initial_heading_rad(self) -> float:
        return float(math.atan2(self._directions[0][1], self._directions[0][0]))

    def motion(self, time_s: np.ndarray) -> Motion:
        return sample_motion(np.asarray(time_s, float), self.position_m, self.euler_rad)

    def imu(self, rate_hz: float, noise: ImuNoise, rng: np.random.Generator) -> tuple[Motion, SynthesisedImu]:
        """The motion and its IMU every 1/rate_hz from 0 to the end of the walk."""
        time_s = np.arange(0.0, self.duration_s, 1.0 / rate_hz)
        motion = self.motion(time_s)
        return motion, synthesise_imu(motion, noise, rng)


class AntennaTrajectory:
    """A route's UWB antenna (the IMU plus the lever arm in the body frame) as the radio emulator
    takes a trajectory, one position at a time: sampled every `period_s` and interpolated
    linearly (the gait's curvature makes that micrometres off, and a packet costs no
    rotation maths)."""

    def __init__(self, route: PedestrianRoute, lever_arm_m, period_s: float = 0.005) -> None:
        time_s = np.arange(0.0, route.duration_s + period_s, period_s)
        motion = route.motion(time_s)
        self._period_s = period_s
        self._positions_m = (motion.position_m + motion.attitude.apply(np.asarray(lever_arm_m, float))).tolist()

    def position_m(self, time_s: float) -> tuple[float, float, float]:
        index, fraction = divmod(max(time_s, 0.0) / self._period_s, 1.0)
        index = int(index)
        if index + 1 >= len(self._positions_m):
            return tuple(self._positions_m[-1])
        before, after = self._positions_m[index], self._positions_m[index + 1]
        return tuple(b + fraction * (a - b) for b, a in zip(before, after, strict=True))


def route_names(environment: Environment) -> list[str]:
    """The environment's trajectory sample sets, the default one first."""
    names = [name for name, spec in environment.sample_sets.items() if isinstance(spec, TrajectorySamples)]
    return sorted(names, key=lambda name: name != environment.default_samples)


def route_from_environment(environment: Environment, name: str, hold_s: float, gait: Gait = Gait()
                           ) -> PedestrianRoute:
    """The route through trajectory sample set `name`, refused when its rounded corners leave
    the free space."""
    spec = environment.sample_sets.get(name)
    if not isinstance(spec, TrajectorySamples):
        raise EnvironmentFileError(f"{environment.source}: no trajectory sample set '{name}' "
                                   f"(trajectories: {', '.join(route_names(environment)) or 'none'})")
    try:
        route = PedestrianRoute(spec.waypoints_m, hold_s, gait)
    except ValueError as error:
        raise EnvironmentFileError(f"{environment.source}: samples.{name}: {error}") from None
    distance_m = np.arange(0.0, route.length_m, ROUTE_CHECK_SPACING_M)
    path_m, _ = route.path(distance_m)
    outside = np.flatnonzero(~environment.free_space_mask(path_m))
    if outside.size:
        raise EnvironmentFileError(f"{environment.source}: samples.{name}: the walked route leaves the free space "
                                   f"at {np.round(path_m[outside[0]], 2).tolist()}")
    return route


def _smoothstep(x: np.ndarray) -> np.ndarray:
    """0 → 1 with zero first and second derivatives at both ends."""
    x = np.clip(x, 0.0, 1.0)
    return x ** 3 * (10 - 15 * x + 6 * x ** 2)


def _integrated_smoothstep(x: np.ndarray) -> np.ndarray:
    """∫₀ˣ smoothstep: 0 before, the quintic's integral inside, x − ½ after."""
    inside = np.clip(x, 0.0, 1.0)
    return np.where(x > 1.0, x - 0.5, inside ** 4 * (2.5 - 3 * inside + inside ** 2))
