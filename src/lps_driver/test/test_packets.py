"""TDoA2, TDoA3 and LPP payloads decode to what the anchor sent; malformed ones are refused with a reason."""

import struct

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from lps_driver.core.frames import SnifferFrame
from lps_driver.core.packets import (
    TDOA2_TYPE,
    TDOA3_TYPE,
    AnchorPosition,
    MalformedPacketError,
    MalformedReason,
    PacketDecoder,
    RemoteReport,
    decode_tdoa2,
    decode_tdoa3,
)
from lps_driver.emulator.packets import encode_lpp_position, encode_tdoa2, encode_tdoa3


def test_tdoa2_fields_sit_at_the_documented_offsets():
    # Anchor 2 (seq 5, TX time 0x11223344) heard anchor 1 (seq 9 at 0x0a0b0c0d, tof 300 ticks).
    payload = bytearray(57)
    payload[0] = TDOA2_TYPE
    payload[1 + 1], payload[1 + 2] = 9, 5
    struct.pack_into("<I", payload, 9 + 4 * 1, 0x0A0B0C0D)
    struct.pack_into("<I", payload, 9 + 4 * 2, 0x11223344)
    struct.pack_into("<H", payload, 41 + 2 * 1, 300)
    packet = decode_tdoa2(2, bytes(payload))
    assert (packet.sequence, packet.tx_time_ticks) == (5, 0x11223344)
    assert packet.remotes == (RemoteReport(1, 9, 0x0A0B0C0D, 300),)
    assert packet.position_m is None


def test_tdoa2_sequence_numbers_keep_seven_bits():
    packet = decode_tdoa2(0, encode_tdoa2(0, 0x85, 1000, {3: (0xFF, 77, 12)}))
    assert packet.sequence == 0x05
    assert packet.remotes[0].sequence == 0x7F


def test_tdoa2_with_lpp_block_carries_the_anchor_position():
    packet = decode_tdoa2(4, encode_tdoa2(4, 1, 2, {}, position_m=(1.5, -2.25, 3.0)))
    assert packet.position_m == (1.5, -2.25, 3.0)


def test_tdoa3_entries_with_and_without_time_of_flight():
    payload = encode_tdoa3(17, 0xDEADBEEF, [(3, 4, 1111, 250), (6, 8, 2222, None)], position_m=(0.5, 0.25, 2.0))
    packet = decode_tdoa3(9, payload)
    assert packet.protocol == TDOA3_TYPE
    assert (packet.anchor_id, packet.sequence, packet.tx_time_ticks) == (9, 17, 0xDEADBEEF)
    assert packet.remotes == (RemoteReport(3, 4, 1111, 250), RemoteReport(6, 8, 2222, None))
    assert packet.position_m == (0.5, 0.25, 2.0)


def test_tdoa3_cut_inside_a_remote_entry_is_refused():
    payload = encode_tdoa3(1, 2, [(3, 4, 5, 6), (7, 8, 9, 10)])
    with pytest.raises(MalformedPacketError, match="remote-anchor entry"):
        decode_tdoa3(1, payload[:-5])


def test_tdoa3_claiming_too_many_remotes_is_refused():
    with pytest.raises(MalformedPacketError, match="claims 9 remote anchors"):
        decode_tdoa3(1, struct.pack("<BBIB", TDOA3_TYPE, 1, 2, 9))


def test_tdoa2_of_wrong_length_is_refused_naming_its_length():
    with pytest.raises(MalformedPacketError, match="TDoA2 packet of 56 bytes") as refused:
        decode_tdoa2(1, encode_tdoa2(1, 1, 1, {})[:-1])
    assert refused.value.reason == MalformedReason.TDOA2_LENGTH


def test_lpp_position_that_is_not_finite_is_refused():
    payload = encode_tdoa2(4, 1, 2, {}, position_m=(1.0, float("nan"), 3.0))
    with pytest.raises(MalformedPacketError, match="not finite") as refused:
        decode_tdoa2(4, payload)
    assert refused.value.reason == MalformedReason.IMPLAUSIBLE_POSITION


def test_standalone_lpp_position_belongs_to_the_destination_anchor():
    frame = SnifferFrame(0, source_id=0xAA, destination_id=5, payload=encode_lpp_position((1.0, 2.0, 3.0)))
    assert PacketDecoder().decode(frame) == AnchorPosition(5, (1.0, 2.0, 3.0))


def test_decoder_counts_malformed_packets_by_fixed_reason_keeping_the_latest_detail():
    decoder = PacketDecoder()
    for size in (56, 40):  # two lengths, one reason
        assert decoder.decode(SnifferFrame(0, 1, 0xFF, encode_tdoa2(1, 1, 1, {})[:size])) is None
    assert dict(decoder.stats.malformed) == {MalformedReason.TDOA2_LENGTH: 2}
    assert decoder.stats.last_malformed.startswith("TDoA2 packet of 40 bytes")


def test_decoder_ignores_packets_of_other_types_counting_them_by_type():
    decoder = PacketDecoder()
    assert decoder.decode(SnifferFrame(0, 1, 0xFF, b"\x05\x00")) is None
    assert dict(decoder.stats.ignored) == {"0x05": 1}
    assert not decoder.stats.malformed


@settings(max_examples=400, deadline=None)
@given(st.integers(0, 255), st.sampled_from([TDOA2_TYPE, TDOA3_TYPE, 0xF0, 0x00]), st.binary(max_size=104))
def test_decoder_never_raises_on_random_payloads(source_id, packet_type, body):
    decoder = PacketDecoder()
    decoder.decode(SnifferFrame(0, source_id, 0xFF, bytes([packet_type]) + body))
    stats = decoder.stats
    assert sum(stats.decoded.values()) + sum(stats.malformed.values()) + sum(stats.ignored.values()) == 1
