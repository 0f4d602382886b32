"""Byte-exact encoders for what an LPS node in sniffer mode writes: frames and anchor packets."""

from __future__ import annotations

import struct
from collections.abc import Mapping, Sequence

from lps_driver.core.dw1000 import ANCHOR_TIMESTAMP_MODULUS, SNIFFER_TIMESTAMP_BITS
from lps_driver.core.frames import FRAME_MAGIC
from lps_driver.core.packets import (
    LPP_ANCHOR_POSITION,
    LPP_TYPE,
    SEQUENCE_MASK,
    TDOA2_SLOTS,
    TDOA2_TYPE,
    TDOA3_HAS_DISTANCE,
    TDOA3_TYPE,
)

BROADCAST_ID = 0xFF
_SNIFFER_MASK = (1 << SNIFFER_TIMESTAMP_BITS) - 1


def encode_frame(rx_timestamp_ticks: int, source_id: int, destination_id: int, payload: bytes) -> bytes:
    size = struct.pack("<H", len(payload))
    return (bytes([FRAME_MAGIC]) + (rx_timestamp_ticks & _SNIFFER_MASK).to_bytes(5, "little")
            + bytes([source_id, destination_id]) + size + payload + size)


def text_line(rx_timestamp_ticks: int, source_id: int, destination_id: int, payload: bytes) -> bytes:
    """The node's default (non-binary) output for one packet."""
    return (f"From {source_id:02x} to {destination_id:02x} @{rx_timestamp_ticks & _SNIFFER_MASK:010x}: "
            f"{payload.hex()}\r\n").encode()


def encode_lpp_position(position_m: Sequence[float]) -> bytes:
    return bytes([LPP_TYPE, LPP_ANCHOR_POSITION]) + struct.pack("<3f", *position_m)


def encode_tdoa2(
    anchor_id: int,
    sequence: int,
    tx_time_ticks: int,
    heard: Mapping[int, tuple[int, int, int]],
    position_m: Sequence[float] | None = None,
) -> bytes:
    """`heard`: slot -> (seq, RX time in this anchor's clock, time of flight in ticks; 0 = unknown)."""
    sequences, timestamps, distances = [0] * TDOA2_SLOTS, [0] * TDOA2_SLOTS, [0] * TDOA2_SLOTS
    for slot, (seq, rx_time, tof) in heard.items():
        sequences[slot], timestamps[slot], distances[slot] = seq, rx_time % ANCHOR_TIMESTAMP_MODULUS, tof
    sequences[anchor_id] = sequence & SEQUENCE_MASK
    timestamps[anchor_id] = tx_time_ticks % ANCHOR_TIMESTAMP_MODULUS
    sequences = [seq & SEQUENCE_MASK for seq in sequences]
    body = struct.pack(f"<B{TDOA2_SLOTS}B{TDOA2_SLOTS}I{TDOA2_SLOTS}H", TDOA2_TYPE, *sequences, *timestamps, *distances)
    return body + (encode_lpp_position(position_m) if position_m is not None else b"")


def encode_tdoa3(
    sequence: int,
    tx_time_ticks: int,
    heard: Sequence[tuple[int, int, int, int | None]],
    position_m: Sequence[float] | None = None,
) -> bytes:
    """`heard`: (remote id, its seq, RX time in this anchor's clock, time of flight or None)."""
    parts = [struct.pack("<BBIB", TDOA3_TYPE, sequence & SEQUENCE_MASK, tx_time_ticks % ANCHOR_TIMESTAMP_MODULUS,
                         len(heard))]
    for remote_id, seq, rx_time, tof in heard:
        flags = (seq & SEQUENCE_MASK) | (TDOA3_HAS_DISTANCE if tof is not None else 0)
        parts.append(struct.pack("<BBI", remote_id, flags, rx_time % ANCHOR_TIMESTAMP_MODULUS))
        if tof is not None:
            parts.append(struct.pack("<H", tof))
    if position_m is not None:
        parts.append(encode_lpp_position(position_m))
    return b"".join(parts)
