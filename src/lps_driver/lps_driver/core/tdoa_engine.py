"""TDOA from pairs of anchor packets received by the sniffer (the Crazyflie's method).

For a packet from anchor An received at tag time rxT(An), the engine

1. updates the tag/An clock correction from An's previous packet;
2. picks a reference anchor Ar among those An reports: the time of flight An<->Ar is known
   and the sequence number An heard from Ar is the one the tag last received from Ar, so
   both heard the same packet (the youngest such packet wins);
3. computes Δtx = tof(Ar, An) + (txAn - rx_An(Ar)) in An's ticks, the interval between the
   two transmissions, and tdoa = rxT(An) - rxT(Ar) - cc·Δtx in tag ticks;
4. rejects the result when |Δd| exceeds the anchor baseline (c·tof less the antenna offset
   the anchors' times of flight carry) plus a margin, or when the reference packet is older
   than one 32-bit wrap.

The frames carry no checksum: one corrupted byte in a time of flight both shifts Δd and
raises the baseline meant to catch it. When the anchors' surveyed positions are given
(`surveyed_m`), the baseline is the surveyed distance, and a time of flight that disagrees
with it by more than `tof_tolerance_m` is rejected as a corrupted frame.

The distance difference is ‖p - a_An‖ - ‖p - a_Ar‖ (anchor_a = Ar, anchor_b = An). Tag
times are the sniffer's 40-bit timestamps unwrapped to an unbounded tick count, so every
interval is exact; anchor fields (32 bits) are unwrapped against the tag's interval.
The sniffer reports no receive power, so the signal-power range-bias correction the
Crazyflie applies (up to about ±11 cm) cannot be applied here.
"""

from __future__ import annotations

import math
from collections import Counter, OrderedDict
from collections.abc import Mapping
from dataclasses import dataclass, field
from enum import StrEnum

from lps_driver.core.clock_correction import ClockCorrection
from lps_driver.core.dw1000 import (
    ANCHOR_TIMESTAMP_MODULUS,
    ANTENNA_OFFSET_M,
    METRES_PER_TICK,
    TICK_FREQUENCY_HZ,
    unwrap_near,
)
from lps_driver.core.packets import AnchorPacket

TIME_OF_FLIGHT_VALIDITY_S = 2.0  # anchors do not move; a stored time of flight stays usable this long


class Rejection(StrEnum):
    """Why a packet gave no TDOA: the fixed set `TdoaEngine.rejections` counts by."""

    CLOCK_NOT_RELIABLE = "clock correction not reliable yet"
    NO_REFERENCE = "no reference anchor heard the same packet"
    STALE_REFERENCE = "reference packet older than a 32-bit wrap"
    BEYOND_BASELINE = "distance difference beyond the anchor baseline"
    TOF_DISAGREES = "time of flight disagrees with the surveyed anchor distance"


@dataclass(frozen=True, slots=True)
class TdoaMeasurement:
    reference_id: int  # anchor_a
    sender_id: int  # anchor_b
    distance_diff_m: float  # ‖p - a_sender‖ - ‖p - a_reference‖
    rx_tag_ticks: int  # unwrapped sniffer time of the sender's packet (the later one)


@dataclass(slots=True)
class _AnchorContext:
    clock: ClockCorrection
    rx_tag_ticks: int = -1  # -1: no packet yet
    tx_time_ticks: int = 0
    sequence: int = -1
    # remote anchor id -> (time of flight in this anchor's ticks, tag ticks when reported)
    times_of_flight: dict[int, tuple[int, int]] = field(default_factory=dict)


class TdoaEngine:
    """Per-anchor contexts (least recently heard evicted beyond `max_anchors`) and the TDOA rules."""

    def __init__(self, max_anchors: int = 16, max_clock_offset_ppm: float = 50.0,
                 baseline_margin_m: float = 0.2, antenna_offset_m: float = ANTENNA_OFFSET_M,
                 surveyed_m: Mapping[int, tuple[float, float, float]] | None = None,
                 tof_tolerance_m: float = 0.5) -> None:
        """`surveyed_m`: anchor id → surveyed position (m), when known."""
        self._max_anchors = max_anchors
        self._max_clock_offset_ppm = max_clock_offset_ppm
        self._baseline_margin_m = baseline_margin_m
        self._antenna_offset_m = antenna_offset_m
        self._surveyed_m = dict(surveyed_m or {})
        self._tof_tolerance_m = tof_tolerance_m
        self._contexts: OrderedDict[int, _AnchorContext] = OrderedDict()
        self.rejections: Counter[Rejection] = Counter()

    def reset(self) -> None:
        """Forget every anchor (the sniffer restarted: its clock starts again)."""
        self._contexts.clear()

    def clock_offsets_ppm(self) -> dict[int, float]:
        """Tag clock rate relative to each anchor's, ppm (positive: the tag runs faster)."""
        return {anchor_id: context.clock.offset_ppm for anchor_id, context in self._contexts.items()}

    def process(self, packet: AnchorPacket, rx_tag_ticks: int) -> TdoaMeasurement | None:
        context = self._context(packet.anchor_id)
        reliable = self._update_clock(context, packet, rx_tag_ticks)
        for remote in packet.remotes:
            if remote.time_of_flight_ticks is not None:
                context.times_of_flight[remote.anchor_id] = (remote.time_of_flight_ticks, rx_tag_ticks)
        context.rx_tag_ticks, context.tx_time_ticks, context.sequence = (
            rx_tag_ticks, packet.tx_time_ticks, packet.sequence)
        if not reliable:
            self.rejections[Rejection.CLOCK_NOT_RELIABLE] += 1
            return None
        return self._measure(context, packet, rx_tag_ticks)

    def _context(self, anchor_id: int) -> _AnchorContext:
        context = self._contexts.get(anchor_id)
        if context is None:
            if len(self._contexts) >= self._max_anchors:
                self._contexts.popitem(last=False)
            context = self._contexts[anchor_id] = _AnchorContext(ClockCorrection(self._max_clock_offset_ppm))
        else:
            self._contexts.move_to_end(anchor_id)
        return context

    @staticmethod
    def _update_clock(context: _AnchorContext, packet: AnchorPacket, rx_tag_ticks: int) -> bool:
        if context.rx_tag_ticks < 0:
            return False
        tag_interval = rx_tag_ticks - context.rx_tag_ticks
        anchor_interval = unwrap_near(packet.tx_time_ticks - context.tx_time_ticks, tag_interval)
        if tag_interval <= 0 or anchor_interval <= 0:
            return False
        return context.clock.update(tag_interval / anchor_interval)

    def _measure(self, context: _AnchorContext, packet: AnchorPacket, rx_tag_ticks: int) -> TdoaMeasurement | None:
        best = None  # (reference rx time, reference id, time of flight, report)
        for remote in packet.remotes:
            reference = self._contexts.get(remote.anchor_id)
            if reference is None or reference.sequence != remote.sequence:
                continue
            tof = self._time_of_flight(context, remote.anchor_id, remote.time_of_flight_ticks, rx_tag_ticks)
            if tof is not None and (best is None or reference.rx_tag_ticks > best[0]):
                best = (reference.rx_tag_ticks, remote.anchor_id, tof, remote)
        if best is None:
            self.rejections[Rejection.NO_REFERENCE] += 1
            return None
        reference_rx, reference_id, tof, report = best
        tag_interval = rx_tag_ticks - reference_rx
        if tag_interval >= ANCHOR_TIMESTAMP_MODULUS:
            self.rejections[Rejection.STALE_REFERENCE] += 1
            return None
        anchor_interval = tof + unwrap_near(packet.tx_time_ticks - report.rx_time_ticks, tag_interval - tof)
        distance_diff_m = (tag_interval - context.clock.ratio * anchor_interval) * METRES_PER_TICK
        baseline_m = tof * METRES_PER_TICK - self._antenna_offset_m
        surveyed_m = self._surveyed_distance_m(reference_id, packet.anchor_id)
        if surveyed_m is not None:
            if abs(baseline_m - surveyed_m) > self._tof_tolerance_m:
                self.rejections[Rejection.TOF_DISAGREES] += 1
                return None
            baseline_m = surveyed_m
        if abs(distance_diff_m) > baseline_m + self._baseline_margin_m:
            self.rejections[Rejection.BEYOND_BASELINE] += 1
            return None
        return TdoaMeasurement(reference_id, packet.anchor_id, distance_diff_m, rx_tag_ticks)

    def _surveyed_distance_m(self, anchor_a: int, anchor_b: int) -> float | None:
        a, b = self._surveyed_m.get(anchor_a), self._surveyed_m.get(anchor_b)
        return None if a is None or b is None else math.dist(a, b)

    @staticmethod
    def _time_of_flight(context: _AnchorContext, remote_id: int, reported: int | None, now_ticks: int) -> int | None:
        if reported is not None:
            return reported
        stored = context.times_of_flight.get(remote_id)
        if stored is None or now_ticks - stored[1] > TIME_OF_FLIGHT_VALIDITY_S * TICK_FREQUENCY_HZ:
            return None
        return stored[0]
