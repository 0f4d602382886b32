"""The radio world an emulated sniffer hears: anchors with drifting clocks, a moving tag, TDMA or random slots.

Everything is computed in true time (seconds, float64): each anchor schedules its
transmissions, stamps them in its own clock (DW1000 delayed TX: 512-tick granularity), the
other anchors and the sniffer receive them after the time of flight and stamp them in
their clocks (truncated to whole ticks). Timestamps are raw, as on Bitcraze anchors: the
signal leaves half the antenna delay after its TX stamp and is stamped half the antenna
delay after it arrives, and the reported times of flight include both halves. Each
`Reception` carries the truth: when the sniffer received the packet and where the tag was.

The tag–anchor link may be obstructed: `RadioScenario.tag_link_error` says, for an anchor and
a tag position, how much longer the path is (excess delay), how much noise the obstruction
adds and whether the sniffer hears the packet at all. The fixed per-anchor `nlos_bias_m` is
one such model.
"""

from __future__ import annotations

import heapq
import math
import random
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass, field
from typing import Protocol

from lps_driver.core.dw1000 import ANTENNA_OFFSET_M, SPEED_OF_LIGHT_M_S, TICK_FREQUENCY_HZ
from lps_driver.core.packets import TDOA3_MAX_REMOTES
from lps_driver.emulator.packets import BROADCAST_ID, encode_frame, encode_tdoa2, encode_tdoa3
from uwb_common.core.anchors import AnchorConstellation

TDOA2_SLOT_TICKS = 1 << 27  # ≈ 2.1 ms
TDOA2_FRAME_TICKS = 1 << 30  # 8 slots, ≈ 16.8 ms
TDOA3_JITTER_S = 0.005
DELAYED_TX_GRANULARITY_TICKS = 512
REMOTE_REPORT_MAX_AGE_S = 0.03  # TDoA3 anchors report what they heard in the last 30 ms


def positions_by_id(constellation: AnchorConstellation) -> dict[int, tuple[float, float, float]]:
    """An anchor file's positions as a `RadioScenario` takes them: plain floats by anchor id."""
    return {anchor_id: tuple(map(float, constellation.position_m(anchor_id))) for anchor_id in constellation.ids}


@dataclass(frozen=True)
class DeviceClock:
    """A DW1000 clock whose rate is off by `offset_ppm` at t = 0 and drifts by `drift_ppm_per_s` (warm-up).

    ticks(t) = offset + f·t·(1 + 1e-6·(offset_ppm + drift_ppm_per_s·t/2))
    """

    offset_ticks: int
    offset_ppm: float
    drift_ppm_per_s: float = 0.0

    def ticks(self, time_s: float) -> float:
        relative = 1e-6 * (self.offset_ppm + 0.5 * self.drift_ppm_per_s * time_s)
        return self.offset_ticks + TICK_FREQUENCY_HZ * time_s * (1.0 + relative)

    def rate_ppm(self, time_s: float) -> float:
        return self.offset_ppm + self.drift_ppm_per_s * time_s

    def time_s(self, ticks: float) -> float:
        time_s = (ticks - self.offset_ticks) / ((1.0 + self.offset_ppm * 1e-6) * TICK_FREQUENCY_HZ)
        for _ in range(2):  # Newton: the drift term is tiny, two steps reach float precision
            rate = TICK_FREQUENCY_HZ * (1.0 + 1e-6 * self.rate_ppm(time_s))
            time_s -= (self.ticks(time_s) - ticks) / rate
        return time_s


Position = tuple[float, float, float]


class Trajectory(Protocol):
    def position_m(self, time_s: float) -> Position:
        """Where the tag's antenna is at true time `time_s`."""


# (anchor id, tag position) -> (excess delay m, extra noise std m, blocked)
TagLinkError = Callable[[int, Position], tuple[float, float, bool]]


def fixed_nlos_bias(bias_m: Mapping[int, float]) -> TagLinkError:
    """A constant extra path per anchor wherever the tag is (none for the others)."""
    return lambda anchor_id, _position_m: (bias_m.get(anchor_id, 0.0), 0.0, False)


@dataclass(frozen=True)
class CircleTrajectory:
    """The tag walks a horizontal circle at constant speed."""

    center_m: tuple[float, float, float]
    radius_m: float
    speed_m_s: float

    def position_m(self, time_s: float) -> tuple[float, float, float]:
        angle = self.speed_m_s * time_s / self.radius_m if self.radius_m > 0 else 0.0
        cx, cy, cz = self.center_m
        return (cx + self.radius_m * math.cos(angle), cy + self.radius_m * math.sin(angle), cz)


@dataclass(frozen=True)
class RadioScenario:
    anchor_positions_m: Mapping[int, tuple[float, float, float]]
    trajectory: Trajectory
    protocol: str = "tdoa2"  # "tdoa2" (TDMA slots) or "tdoa3" (random rates)
    anchor_clock_ppm_limit: float = 25.0  # anchor clock offsets drawn from ±limit
    anchor_drift_ppm_per_s_limit: float = 0.0  # and their drift (warming up) from ±this
    sniffer_clock_ppm: float = 12.0
    noise_stddev_m: float = 0.0  # added to the sniffer's range to each anchor
    nlos_bias_m: Mapping[int, float] = field(default_factory=dict)  # extra path to the sniffer, by anchor
    tag_link_error: TagLinkError | None = None  # instead of nlos_bias_m: an error that depends on the tag's position
    tag_packet_loss: float = 0.0  # probability the sniffer misses a packet
    anchor_packet_loss: float = 0.0  # probability an anchor misses another's packet
    send_positions: bool = True  # append the LPP anchor-position block
    antenna_delay_m: float = ANTENNA_OFFSET_M  # TX + RX antenna delay of every device
    seed: int = 0


@dataclass(frozen=True)
class Reception:
    """One packet the sniffer received, and the truth behind it."""

    time_s: float
    anchor_id: int
    destination_id: int
    payload: bytes
    rx_timestamp_ticks: int  # sniffer clock, not yet truncated to 40 bits
    tag_position_m: tuple[float, float, float]

    def sniffer_frame(self) -> bytes:
        return encode_frame(self.rx_timestamp_ticks, self.anchor_id, self.destination_id, self.payload)


@dataclass
class _Anchor:
    anchor_id: int
    position_m: tuple[float, float, float]
    clock: DeviceClock
    sequence: int = 0
    heard: dict[int, tuple[int, int, int, float]] = field(default_factory=dict)  # id -> seq, rx ticks, tof, time


class RadioWorld:
    def __init__(self, scenario: RadioScenario) -> None:
        if scenario.protocol not in ("tdoa2", "tdoa3"):
            raise ValueError(f"protocol must be tdoa2 or tdoa3, not {scenario.protocol!r}")
        if scenario.protocol == "tdoa2" and not set(scenario.anchor_positions_m) <= set(range(8)):
            raise ValueError("TDoA2 anchors must have ids 0-7 (one TDMA slot each)")
        if scenario.nlos_bias_m and scenario.tag_link_error is not None:
            raise ValueError("give nlos_bias_m or tag_link_error, not both")
        self.scenario = scenario
        self._tag_link_error = scenario.tag_link_error or fixed_nlos_bias(scenario.nlos_bias_m)
        self._random = random.Random(scenario.seed)
        limit = scenario.anchor_clock_ppm_limit
        self.anchors = {
            anchor_id: _Anchor(anchor_id, tuple(position), DeviceClock(
                self._random.randrange(1 << 40), self._random.uniform(-limit, limit),
                self._random.uniform(-1.0, 1.0) * scenario.anchor_drift_ppm_per_s_limit))
            for anchor_id, position in sorted(scenario.anchor_positions_m.items())
        }
        self.sniffer_clock = DeviceClock(self._random.randrange(1 << 40), scenario.sniffer_clock_ppm)

    def true_distance_diff_m(self, position_m, sender_id: int, reference_id: int) -> float:
        """‖p - a_sender‖ - ‖p - a_reference‖ (the Tdoa message's distance_diff)."""
        anchors = self.scenario.anchor_positions_m
        return math.dist(position_m, anchors[sender_id]) - math.dist(position_m, anchors[reference_id])

    def receptions(self, duration_s: float) -> Iterator[Reception]:
        """Every packet the sniffer receives in [0, duration_s), in time order."""
        for tx_time_s, anchor_id in self._transmissions(duration_s):
            reception = self._transmit(self.anchors[anchor_id], tx_time_s)
            if reception is not None:
                yield reception

    def _transmissions(self, duration_s: float) -> Iterator[tuple[float, int]]:
        if self.scenario.protocol == "tdoa2":
            frame_s, slot_s = TDOA2_FRAME_TICKS / TICK_FREQUENCY_HZ, TDOA2_SLOT_TICKS / TICK_FREQUENCY_HZ
            frame = 0
            while frame * frame_s < duration_s:
                for anchor_id in self.anchors:
                    yield frame * frame_s + anchor_id * slot_s, anchor_id
                frame += 1
            return
        rate_hz = min(max(400.0 / len(self.anchors), 20.0), 50.0)  # 400/(N_seen + 1), clamped
        queue = [(self._random.uniform(0.0, 1.0 / rate_hz), anchor_id) for anchor_id in self.anchors]
        heapq.heapify(queue)
        while queue[0][0] < duration_s:
            time_s, anchor_id = heapq.heappop(queue)
            yield time_s, anchor_id
            interval_s = 1.0 / rate_hz + self._random.uniform(-TDOA3_JITTER_S, TDOA3_JITTER_S)
            heapq.heappush(queue, (time_s + interval_s, anchor_id))

    def _transmit(self, anchor: _Anchor, scheduled_s: float) -> Reception | None:
        granularity = DELAYED_TX_GRANULARITY_TICKS
        half_delay_s = 0.5 * self.scenario.antenna_delay_m / SPEED_OF_LIGHT_M_S
        tx_ticks = math.ceil(anchor.clock.ticks(scheduled_s) / granularity) * granularity
        tx_time_s = anchor.clock.time_s(tx_ticks) + half_delay_s  # when the signal leaves the antenna
        payload = self._payload(anchor, tx_ticks, tx_time_s)
        for other in self.anchors.values():
            if other is not anchor and self._random.random() >= self.scenario.anchor_packet_loss:
                flight_s = math.dist(anchor.position_m, other.position_m) / SPEED_OF_LIGHT_M_S
                rx_ticks = math.floor(other.clock.ticks(tx_time_s + flight_s + half_delay_s))
                tof_ticks = round((flight_s + 2 * half_delay_s) * TICK_FREQUENCY_HZ
                                  * (1.0 + other.clock.rate_ppm(tx_time_s) * 1e-6))
                other.heard[anchor.anchor_id] = (anchor.sequence, rx_ticks, tof_ticks, tx_time_s)
        anchor.sequence = (anchor.sequence + 1) % 128
        if self._random.random() < self.scenario.tag_packet_loss:
            return None
        tag_position = self.scenario.trajectory.position_m(tx_time_s)
        excess_delay_m, extra_std_m, blocked = self._tag_link_error(anchor.anchor_id, tag_position)
        if blocked:
            return None
        path_m = math.dist(tag_position, anchor.position_m) + excess_delay_m
        noise_std_m = math.hypot(self.scenario.noise_stddev_m, extra_std_m)
        if noise_std_m > 0:
            path_m += self._random.gauss(0.0, noise_std_m)
        rx_time_s = tx_time_s + path_m / SPEED_OF_LIGHT_M_S
        return Reception(
            time_s=rx_time_s, anchor_id=anchor.anchor_id, destination_id=BROADCAST_ID, payload=payload,
            rx_timestamp_ticks=math.floor(self.sniffer_clock.ticks(rx_time_s + half_delay_s)),
            tag_position_m=self.scenario.trajectory.position_m(rx_time_s),
        )

    def _payload(self, anchor: _Anchor, tx_ticks: int, tx_time_s: float) -> bytes:
        position = anchor.position_m if self.scenario.send_positions else None
        if self.scenario.protocol == "tdoa2":
            heard = {other: (seq, rx, tof) for other, (seq, rx, tof, _) in anchor.heard.items()}
            return encode_tdoa2(anchor.anchor_id, anchor.sequence, tx_ticks, heard, position)
        # The packet has room for TDOA3_MAX_REMOTES reports (the firmware's limit): the freshest.
        fresh = sorted(((heard_s, other) for other, (_, _, _, heard_s) in anchor.heard.items()
                        if tx_time_s - heard_s <= REMOTE_REPORT_MAX_AGE_S), reverse=True)[:TDOA3_MAX_REMOTES]
        recent = [
            # Times of flight on every other packet: the tag must also use the ones it stored.
            (other, seq, rx, tof if (anchor.sequence + other) % 2 == 0 else None)
            for other, (seq, rx, tof, _) in sorted((other, anchor.heard[other]) for _, other in fresh)
        ]
        return encode_tdoa3(anchor.sequence, tx_ticks, recent, position)

