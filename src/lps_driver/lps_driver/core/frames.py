"""Frame reader for the LPS sniffer's binary stream.

Frame layout (little-endian): 0xBC, 40-bit RX timestamp, source id, destination id,
u16 payload length N, N payload bytes, N again. The reader scans for 0xBC and accepts a
candidate only when N is plausible and the trailing copy of N matches; otherwise it
restarts one byte after that 0xBC. Boot text, garbage and cut frames therefore cost only
the bytes they occupy, and the counters say how much was skipped.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass

FRAME_MAGIC = 0xBC
HEADER_SIZE = 10  # magic, 5-byte timestamp, source, destination, u16 length
FRAME_OVERHEAD = HEADER_SIZE + 2  # plus the trailing length
MAX_PAYLOAD_SIZE = 104  # standard IEEE 802.15.4 frame: 127 bytes minus the MAC header

_LENGTH = struct.Struct("<H")
_MAGIC_BYTE = bytes([FRAME_MAGIC])


@dataclass(frozen=True, slots=True)
class SnifferFrame:
    rx_timestamp_ticks: int  # 40-bit, the sniffer's DW1000 clock
    source_id: int
    destination_id: int
    payload: bytes


@dataclass(slots=True)
class FrameReaderStats:
    frames: int = 0
    resyncs: int = 0  # 0xBC candidates rejected
    bytes_skipped: int = 0  # bytes that belonged to no accepted frame


class FrameReader:
    """Incremental parser: `feed()` bytes in any chunking, get the complete frames back."""

    def __init__(self) -> None:
        self._buffer = bytearray()
        self.stats = FrameReaderStats()

    def reset(self) -> None:
        """Forget a partial frame (the port was closed and reopened)."""
        self.stats.bytes_skipped += len(self._buffer)
        self._buffer.clear()

    def feed(self, data: bytes) -> list[SnifferFrame]:
        self._buffer += data
        frames: list[SnifferFrame] = []
        buffer = self._buffer
        position = 0
        while True:
            start = buffer.find(_MAGIC_BYTE, position)
            if start < 0:
                self.stats.bytes_skipped += len(buffer) - position
                position = len(buffer)
                break
            self.stats.bytes_skipped += start - position
            verdict = self._frame_length_at(buffer, start)
            if verdict is None:  # incomplete: wait for more bytes
                position = start
                break
            if verdict == 0:
                self._reject_candidate()
                position = start + 1
                continue
            inner = self._overlapping_frame_start(buffer, start, start + verdict)
            if inner is None:  # an overlapping candidate is still incomplete
                position = start
                break
            if inner >= 0:
                # A frame cut short and followed by one of the same length passes the
                # length checks; the real frame that starts inside it wins.
                self._reject_candidate()
                self.stats.bytes_skipped += inner - start - 1
                position = inner
                continue
            frames.append(_decode_frame(buffer, start, verdict))
            self.stats.frames += 1
            position = start + verdict
        del buffer[:position]
        return frames

    def _reject_candidate(self) -> None:
        """The 0xBC just tried starts no frame: resynchronise one byte later."""
        self.stats.resyncs += 1
        self.stats.bytes_skipped += 1

    @staticmethod
    def _frame_length_at(buffer: bytearray, start: int) -> int | None:
        """Total length of a valid frame at `start`, 0 if there is none, None if undecided yet."""
        if len(buffer) - start < HEADER_SIZE:
            return None
        (payload_size,) = _LENGTH.unpack_from(buffer, start + 8)
        if payload_size > MAX_PAYLOAD_SIZE:
            return 0
        end = start + FRAME_OVERHEAD + payload_size
        if len(buffer) < end:
            return None
        (trailing_size,) = _LENGTH.unpack_from(buffer, end - 2)
        return end - start if trailing_size == payload_size else 0

    @classmethod
    def _overlapping_frame_start(cls, buffer: bytearray, start: int, end: int) -> int | None:
        """Start of a valid frame beginning inside [start, end) and ending after `end`.

        -1 when there is none, None when a candidate cannot be decided yet.
        """
        inner = buffer.find(_MAGIC_BYTE, start + 1, end)
        while inner >= 0:
            length = cls._frame_length_at(buffer, inner)
            if length is None:
                return None
            if length and inner + length > end:
                return inner
            inner = buffer.find(_MAGIC_BYTE, inner + 1, end)
        return -1


def _decode_frame(buffer: bytearray, start: int, length: int) -> SnifferFrame:
    return SnifferFrame(
        rx_timestamp_ticks=int.from_bytes(buffer[start + 1:start + 6], "little"),
        source_id=buffer[start + 6],
        destination_id=buffer[start + 7],
        payload=bytes(buffer[start + HEADER_SIZE:start + length - 2]),
    )
