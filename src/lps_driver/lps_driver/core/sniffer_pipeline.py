"""From raw sniffer bytes to stamped TDOA measurements, with the counters diagnostics need.

One `SnifferPipeline` per device: frame reader -> packet decoder -> 40-bit unwrap ->
sniffer-to-host clock -> TDOA engine. It is fed from the serial thread and read (health,
anchor positions) from the node's thread, so every public method takes the lock.
"""

from __future__ import annotations

import threading
from collections import Counter
from dataclasses import dataclass, field

from lps_driver.core.clock_mapping import SnifferClockUnwrapper, SnifferToHostClock
from lps_driver.core.frames import FrameReader
from lps_driver.core.packets import AnchorPacket, AnchorPosition, MalformedReason, PacketDecoder
from lps_driver.core.tdoa_engine import Rejection, TdoaEngine


@dataclass(frozen=True, slots=True)
class StampedTdoa:
    reference_id: int
    sender_id: int
    distance_diff_m: float
    host_time_s: float  # when the later packet reached the sniffer, on the host clock


@dataclass(frozen=True)
class AnchorHealth:
    packet_rate_hz: float
    clock_offset_ppm: float | None  # tag relative to the anchor; None until estimated
    silent_for_s: float


@dataclass(frozen=True)
class PipelineHealth:
    interval_s: float
    frame_rate_hz: float
    tdoa_rate_hz: float
    frames: int
    resyncs: int
    bytes_skipped: int
    malformed: dict[str, int]  # by MalformedReason, every reason present
    rejections: dict[str, int]  # by Rejection, every reason present
    sniffer_drift_ppm: float | None
    clock_readings_ignored: int  # timestamps that disagreed with the host-clock fit by far
    clock_readings_delayed: int  # frames the host read late (a stall): stamped by the fit all the same
    clock_restarts: int  # the sniffer's clock jumped for good (it restarted)
    last_malformed: str = ""  # the detail of the latest malformed packet
    anchors: dict[int, AnchorHealth] = field(default_factory=dict)


class SnifferPipeline:
    def __init__(self, engine: TdoaEngine | None = None, host_clock: SnifferToHostClock | None = None) -> None:
        self._lock = threading.Lock()
        self._reader = FrameReader()
        self._decoder = PacketDecoder()
        self._unwrapper = SnifferClockUnwrapper()
        self._host_clock = host_clock or SnifferToHostClock()
        self._engine = engine or TdoaEngine()
        self._anchor_positions: dict[int, tuple[float, float, float]] = {}
        self._packets_by_anchor: Counter = Counter()
        self._last_heard_s: dict[int, float] = {}
        self._tdoa_count = 0
        self._snapshot: tuple[float, int, int, Counter] | None = None  # time, frames, tdoas, packets

    def restart(self) -> None:
        """The device was (re)opened: a partial frame and the sniffer's clock history are void."""
        with self._lock:
            self._reader.reset()
            self._unwrapper.reset()
            self._host_clock.reset()
            self._engine.reset()

    def feed(self, data: bytes, host_time_s: float) -> list[StampedTdoa]:
        """Bytes read at `host_time_s`; returns the TDOA measurements they completed."""
        with self._lock:
            results = []
            for frame in self._reader.feed(data):
                packet = self._decoder.decode(frame)
                if packet is None:
                    continue
                if isinstance(packet, AnchorPosition):
                    self._anchor_positions[packet.anchor_id] = packet.position_m
                    continue
                measurement = self._process(packet, frame.rx_timestamp_ticks, host_time_s)
                if measurement is not None:
                    results.append(measurement)
            self._tdoa_count += len(results)
            return results

    def _process(self, packet: AnchorPacket, rx_timestamp_ticks: int, host_time_s: float) -> StampedTdoa | None:
        ticks = self._unwrapper.unwrap(rx_timestamp_ticks)
        self._host_clock.add(ticks, host_time_s)
        self._packets_by_anchor[packet.anchor_id] += 1
        self._last_heard_s[packet.anchor_id] = host_time_s
        if packet.position_m is not None:
            self._anchor_positions[packet.anchor_id] = packet.position_m
        measurement = self._engine.process(packet, ticks)
        if measurement is None:
            return None
        return StampedTdoa(measurement.reference_id, measurement.sender_id, measurement.distance_diff_m,
                           self._host_clock.host_time_s(measurement.rx_tag_ticks))

    def anchor_positions(self) -> dict[int, tuple[float, float, float]]:
        """Anchor positions announced over the air (LPP), by anchor id."""
        with self._lock:
            return dict(self._anchor_positions)

    def health(self, now_s: float) -> PipelineHealth:
        """Counters since start and rates since the previous call."""
        with self._lock:
            frames = self._reader.stats.frames
            previous = self._snapshot or (now_s, frames, self._tdoa_count, Counter())
            interval_s = max(now_s - previous[0], 1e-9)
            offsets = self._engine.clock_offsets_ppm()
            anchors = {
                anchor_id: AnchorHealth(
                    packet_rate_hz=(count - previous[3][anchor_id]) / interval_s,
                    clock_offset_ppm=offsets.get(anchor_id),
                    silent_for_s=now_s - self._last_heard_s[anchor_id],
                )
                for anchor_id, count in sorted(self._packets_by_anchor.items())
            }
            health = PipelineHealth(
                interval_s=interval_s if self._snapshot else 0.0,
                frame_rate_hz=(frames - previous[1]) / interval_s,
                tdoa_rate_hz=(self._tdoa_count - previous[2]) / interval_s,
                frames=frames,
                resyncs=self._reader.stats.resyncs,
                bytes_skipped=self._reader.stats.bytes_skipped,
                malformed={reason: self._decoder.stats.malformed[reason] for reason in MalformedReason},
                rejections={reason: self._engine.rejections[reason] for reason in Rejection},
                sniffer_drift_ppm=self._host_clock.drift_ppm if self._host_clock.ready else None,
                clock_readings_ignored=self._host_clock.ignored_readings,
                clock_readings_delayed=self._host_clock.delayed_readings,
                clock_restarts=self._host_clock.restarts,
                last_malformed=self._decoder.stats.last_malformed,
                anchors=anchors,
            )
            self._snapshot = (now_s, frames, self._tdoa_count, Counter(self._packets_by_anchor))
            return health
