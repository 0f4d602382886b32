"""Decoders for the anchor packets the sniffer forwards: TDoA2 (0x22), TDoA3 (0x30), LPP (0xF0).

Every anchor packet decodes to one `AnchorPacket`: the sender's sequence number and TX time
(low 32 bits of its DW1000 clock) and what it reports about the other anchors it heard.
Malformed packets raise `MalformedPacketError`: one of the fixed `MalformedReason`s (what
`PacketDecoder` counts them by, so the counters are a fixed set) and a message with the detail.
"""

from __future__ import annotations

import math
import struct
from collections import Counter
from dataclasses import dataclass
from enum import StrEnum

from lps_driver.core.frames import SnifferFrame

TDOA2_TYPE = 0x22
TDOA3_TYPE = 0x30
LPP_TYPE = 0xF0
LPP_ANCHOR_POSITION = 0x01

TDOA2_SLOTS = 8
TDOA2_SIZE = 57  # type, 8 seq, 8 u32 timestamps, 8 u16 distances
TDOA3_HEADER_SIZE = 7  # type, seq, u32 TX time, remote count
TDOA3_MAX_REMOTES = 8
LPP_POSITION_SIZE = 14  # 0xF0, 0x01, float32 x, y, z
SEQUENCE_MASK = 0x7F
TDOA3_HAS_DISTANCE = 0x80

_TDOA2_BODY = struct.Struct(f"<{TDOA2_SLOTS}B{TDOA2_SLOTS}I{TDOA2_SLOTS}H")
_TDOA3_HEADER = struct.Struct("<BBIB")
_TDOA3_REMOTE = struct.Struct("<BBI")
_TOF = struct.Struct("<H")
_POSITION = struct.Struct("<3f")
MAX_POSITION_M = 1e6  # an anchor position beyond 1000 km is corruption, not a survey


class MalformedReason(StrEnum):
    TDOA2_LENGTH = "TDoA2 packet of the wrong length"
    TDOA2_ANCHOR_ID = "TDoA2 packet from an anchor id beyond the 8 slots"
    TDOA3_SHORT_HEADER = "TDoA3 packet shorter than its header"
    TDOA3_REMOTE_COUNT = "TDoA3 packet claiming too many remote anchors"
    TDOA3_CUT_REMOTE = "TDoA3 packet ending inside a remote-anchor entry"
    TDOA3_CUT_TIME_OF_FLIGHT = "TDoA3 packet ending inside a time of flight"
    NOT_LPP_POSITION = "trailing bytes that are no LPP anchor position"
    IMPLAUSIBLE_POSITION = "LPP anchor position not finite or implausibly far"


class MalformedPacketError(ValueError):
    """A packet that cannot be what its type byte says: a fixed `reason`, the detail in the message."""

    def __init__(self, reason: MalformedReason, detail: str) -> None:
        super().__init__(detail)
        self.reason = reason


@dataclass(frozen=True, slots=True)
class RemoteReport:
    """What the sender says about one other anchor it heard."""

    anchor_id: int
    sequence: int  # seq of the last packet the sender heard from that anchor
    rx_time_ticks: int  # its reception time in the sender's clock, low 32 bits
    time_of_flight_ticks: int | None  # sender <-> anchor, in the sender's ticks; None if not reported


@dataclass(frozen=True, slots=True)
class AnchorPacket:
    protocol: int  # TDOA2_TYPE or TDOA3_TYPE
    anchor_id: int
    sequence: int
    tx_time_ticks: int  # low 32 bits of the sender's clock
    remotes: tuple[RemoteReport, ...]
    position_m: tuple[float, float, float] | None  # the sender's own position, from an LPP block


@dataclass(frozen=True, slots=True)
class AnchorPosition:
    """A standalone LPP anchor-position packet (sent to `anchor_id` to tell it where it is)."""

    anchor_id: int
    position_m: tuple[float, float, float]


def decode_tdoa2(anchor_id: int, payload: bytes) -> AnchorPacket:
    if len(payload) not in (TDOA2_SIZE, TDOA2_SIZE + LPP_POSITION_SIZE):
        raise MalformedPacketError(MalformedReason.TDOA2_LENGTH, f"TDoA2 packet of {len(payload)} bytes (expected "
                                   f"{TDOA2_SIZE} or {TDOA2_SIZE + LPP_POSITION_SIZE})")
    if anchor_id >= TDOA2_SLOTS:
        raise MalformedPacketError(MalformedReason.TDOA2_ANCHOR_ID,
                                   f"TDoA2 packet from anchor {anchor_id} (slots are 0-{TDOA2_SLOTS - 1})")
    fields = _TDOA2_BODY.unpack_from(payload, 1)
    sequences, timestamps, distances = fields[:8], fields[8:16], fields[16:]
    remotes = tuple(
        RemoteReport(slot, sequences[slot] & SEQUENCE_MASK, timestamps[slot], distances[slot] or None)
        for slot in range(TDOA2_SLOTS)
        if slot != anchor_id and timestamps[slot] != 0
    )
    return AnchorPacket(
        protocol=TDOA2_TYPE, anchor_id=anchor_id, sequence=sequences[anchor_id] & SEQUENCE_MASK,
        tx_time_ticks=timestamps[anchor_id], remotes=remotes,
        position_m=_lpp_position(payload[TDOA2_SIZE:]) if len(payload) > TDOA2_SIZE else None,
    )


def decode_tdoa3(anchor_id: int, payload: bytes) -> AnchorPacket:
    if len(payload) < TDOA3_HEADER_SIZE:
        raise MalformedPacketError(MalformedReason.TDOA3_SHORT_HEADER,
                                   f"TDoA3 packet of {len(payload)} bytes is shorter than its header")
    _, sequence, tx_time, remote_count = _TDOA3_HEADER.unpack_from(payload)
    if remote_count > TDOA3_MAX_REMOTES:
        raise MalformedPacketError(MalformedReason.TDOA3_REMOTE_COUNT,
                                   f"TDoA3 packet claims {remote_count} remote anchors (at most {TDOA3_MAX_REMOTES})")
    offset = TDOA3_HEADER_SIZE
    remotes = []
    for _ in range(remote_count):
        if offset + _TDOA3_REMOTE.size > len(payload):
            raise MalformedPacketError(MalformedReason.TDOA3_CUT_REMOTE,
                                       f"TDoA3 packet of {len(payload)} bytes ends inside remote-anchor entry "
                                       f"{len(remotes) + 1} of {remote_count}")
        remote_id, flags, rx_time = _TDOA3_REMOTE.unpack_from(payload, offset)
        offset += _TDOA3_REMOTE.size
        tof = None
        if flags & TDOA3_HAS_DISTANCE:
            if offset + _TOF.size > len(payload):
                raise MalformedPacketError(MalformedReason.TDOA3_CUT_TIME_OF_FLIGHT,
                                           f"TDoA3 packet of {len(payload)} bytes ends inside the time of flight "
                                           f"of remote-anchor entry {len(remotes) + 1}")
            (tof,) = _TOF.unpack_from(payload, offset)
            offset += _TOF.size
        remotes.append(RemoteReport(remote_id, flags & SEQUENCE_MASK, rx_time, tof or None))
    rest = payload[offset:]
    if rest and len(rest) != LPP_POSITION_SIZE:
        raise MalformedPacketError(MalformedReason.NOT_LPP_POSITION,
                                   f"TDoA3 packet has {len(rest)} trailing bytes that are no LPP position block")
    return AnchorPacket(
        protocol=TDOA3_TYPE, anchor_id=anchor_id, sequence=sequence & SEQUENCE_MASK, tx_time_ticks=tx_time,
        remotes=tuple(remote for remote in remotes if remote.anchor_id != anchor_id and remote.rx_time_ticks),
        position_m=_lpp_position(rest) if rest else None,
    )


def _lpp_position(block: bytes) -> tuple[float, float, float]:
    if len(block) != LPP_POSITION_SIZE or block[0] != LPP_TYPE or block[1] != LPP_ANCHOR_POSITION:
        raise MalformedPacketError(MalformedReason.NOT_LPP_POSITION,
                                   f"block {block[:2].hex()} of {len(block)} bytes is no LPP anchor position")
    position = _POSITION.unpack_from(block, 2)
    if not all(math.isfinite(value) and abs(value) < MAX_POSITION_M for value in position):
        raise MalformedPacketError(MalformedReason.IMPLAUSIBLE_POSITION,
                                   f"LPP anchor position {position} m is not finite or beyond {MAX_POSITION_M:g} m")
    return position


@dataclass(slots=True)
class DecoderStats:
    decoded: Counter  # by packet kind name
    malformed: Counter  # by MalformedReason
    ignored: Counter  # by type byte: packets of no interest (other LPP commands, ranging, ...)
    last_malformed: str = ""  # the detail of the latest malformed packet


class PacketDecoder:
    """Turns sniffer frames into anchor packets and LPP positions, counting what it refuses."""

    def __init__(self) -> None:
        self.stats = DecoderStats(Counter(), Counter(), Counter())

    def decode(self, frame: SnifferFrame) -> AnchorPacket | AnchorPosition | None:
        payload = frame.payload
        packet_type = payload[0] if payload else None
        try:
            if packet_type == TDOA2_TYPE:
                packet = decode_tdoa2(frame.source_id, payload)
            elif packet_type == TDOA3_TYPE:
                packet = decode_tdoa3(frame.source_id, payload)
            elif packet_type == LPP_TYPE and len(payload) > 1 and payload[1] == LPP_ANCHOR_POSITION:
                packet = AnchorPosition(frame.destination_id, _lpp_position(payload))
            else:
                self.stats.ignored["empty" if packet_type is None else f"0x{packet_type:02x}"] += 1
                return None
        except MalformedPacketError as error:
            self.stats.malformed[error.reason] += 1
            self.stats.last_malformed = str(error)
            return None
        self.stats.decoded[_KIND[packet_type]] += 1
        return packet


_KIND = {TDOA2_TYPE: "tdoa2", TDOA3_TYPE: "tdoa3", LPP_TYPE: "lpp_position"}
