"""The frame reader finds every sniffer frame in a byte stream, whatever surrounds or splits it."""

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from lps_driver.core.frames import FRAME_MAGIC, FRAME_OVERHEAD, MAX_PAYLOAD_SIZE, FrameReader, SnifferFrame
from lps_driver.emulator.packets import encode_frame

# 0xBC, timestamp 0x0102030405 (LE), from 0x07 to 0xFF, N = 3, payload 22 aa bb, N again.
HAND_WRITTEN_FRAME = bytes.fromhex("bc0504030201" "07ff" "0300" "22aabb" "0300")


def test_hand_written_frame_decodes_every_field():
    (frame,) = FrameReader().feed(HAND_WRITTEN_FRAME)
    assert frame == SnifferFrame(rx_timestamp_ticks=0x0102030405, source_id=7, destination_id=0xFF,
                                 payload=b"\x22\xaa\xbb")


def test_frame_split_across_reads_is_decoded_once_complete():
    reader = FrameReader()
    assert reader.feed(HAND_WRITTEN_FRAME[:5]) == []
    assert reader.feed(HAND_WRITTEN_FRAME[5:11]) == []
    assert len(reader.feed(HAND_WRITTEN_FRAME[11:])) == 1


def test_boot_text_before_frames_is_skipped_and_counted():
    text = b"LPS node booting\r\nMode: Sniffer\r\n"
    reader = FrameReader()
    frames = reader.feed(text + HAND_WRITTEN_FRAME)
    assert len(frames) == 1
    assert reader.stats.bytes_skipped == len(text)


def test_length_above_the_standard_frame_maximum_forces_a_resync():
    bogus = bytes([FRAME_MAGIC]) + bytes(7) + (MAX_PAYLOAD_SIZE + 1).to_bytes(2, "little")
    reader = FrameReader()
    assert len(reader.feed(bogus + HAND_WRITTEN_FRAME)) == 1
    assert reader.stats.resyncs == 1


def test_cut_frame_followed_by_a_frame_of_the_same_length_yields_the_complete_one():
    # Cut 10 bytes short, the next frame's length field lands where the trailing length
    # should be: the lengths agree, yet the complete frame that starts inside must win.
    complete = encode_frame(42, 3, 0xFF, bytes(range(1, 58)))
    cut = encode_frame(41, 2, 0xFF, bytes(range(2, 59)))[:-10]
    reader = FrameReader()
    frames = reader.feed(cut + complete + HAND_WRITTEN_FRAME)
    assert frames[0].rx_timestamp_ticks == 42
    assert frames[0].payload == bytes(range(1, 58))
    assert len(frames) == 2


def test_payload_containing_the_magic_byte_is_decoded():
    payload = bytes([0x22, FRAME_MAGIC, 0, 0, 0, FRAME_MAGIC, 9])
    frames = FrameReader().feed(encode_frame(7, 1, 2, payload) + HAND_WRITTEN_FRAME)
    assert [frame.payload for frame in frames] == [payload, b"\x22\xaa\xbb"]


@settings(max_examples=300, deadline=None)
@given(st.binary(max_size=600), st.integers(min_value=1, max_value=64))
def test_arbitrary_bytes_in_any_chunking_never_raise(data, chunk_size):
    reader = FrameReader()
    for start in range(0, len(data), chunk_size):
        for frame in reader.feed(data[start:start + chunk_size]):
            assert len(frame.payload) <= MAX_PAYLOAD_SIZE
    assert reader.stats.frames + reader.stats.bytes_skipped <= len(data)


# Frames whose only 0xBC is their magic: garbage may fabricate frames of its own, but a
# real frame can only be mistaken for garbage if it contains another candidate start.
_clean_bytes = st.binary(max_size=MAX_PAYLOAD_SIZE).map(lambda b: b.replace(bytes([FRAME_MAGIC]), b"\x00"))
_frames = st.builds(
    encode_frame,
    st.integers(0, (1 << 40) - 1).filter(lambda t: FRAME_MAGIC not in t.to_bytes(5, "little")),
    st.integers(0, 255).filter(lambda i: i != FRAME_MAGIC),
    st.integers(0, 255).filter(lambda i: i != FRAME_MAGIC),
    _clean_bytes,
)
_garbage = st.one_of(
    st.binary(max_size=40),
    _frames.flatmap(lambda frame: st.integers(1, len(frame) - 1).map(lambda cut: frame[:cut])),  # a cut frame
    st.just(b"LPS node v2\r\nMode: Sniffer\r\n"),
)


# Derandomized: the same examples every run. Random search finds, now and then, garbage that
# forms a valid frame with the start of the next one (see the xfail below), which would make
# CI fail by chance; that case is pinned there instead.
@settings(max_examples=300, deadline=None, derandomize=True)
@given(st.lists(st.tuples(_garbage, _frames), min_size=1, max_size=8), st.integers(min_value=1, max_value=97))
def test_every_frame_embedded_in_garbage_is_decoded(pieces, chunk_size):
    # A candidate frame is decided once its claimed length has arrived, so the stream goes on
    # for one longest frame after the last one, as a live stream does.
    stream = b"".join(garbage + frame for garbage, frame in pieces) + bytes(FRAME_OVERHEAD + MAX_PAYLOAD_SIZE)
    reader = FrameReader()
    decoded = []
    for start in range(0, len(stream), chunk_size):
        decoded += [encode_frame(f.rx_timestamp_ticks, f.source_id, f.destination_id, f.payload)
                    for f in reader.feed(stream[start:start + chunk_size])]
    remaining = iter(decoded)
    for _, frame in pieces:  # in order, possibly with frames the garbage fabricated in between
        assert any(candidate == frame for candidate in remaining), f"lost {frame.hex()}"


@pytest.mark.xfail(strict=True, reason="known: without a checksum, a 0xBC in garbage followed by zeros forms a "
                                       "valid empty frame that swallows the start of the next real frame")
def test_garbage_that_forms_a_frame_with_the_next_one_does_not_swallow_it():
    lost = encode_frame(0, 0, 0, b"\x00\x00\x00")
    stream = (b"\xbc\x00\x00\x00\x00\x00" + encode_frame(11520, 0, 0, b"") + bytes(19) + lost + b"\x00"
              + encode_frame(11520, 0, 0, b"") + bytes(FRAME_OVERHEAD + MAX_PAYLOAD_SIZE))
    decoded = [encode_frame(f.rx_timestamp_ticks, f.source_id, f.destination_id, f.payload)
               for f in FrameReader().feed(stream)]
    assert lost in decoded
