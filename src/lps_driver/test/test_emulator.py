"""The emulator behaves like the node firmware and its radio world like TDoA2/TDoA3 anchors."""

import itertools
import os
import select
import time

import pytest

from lps_driver.core.frames import FRAME_OVERHEAD, MAX_PAYLOAD_SIZE, FrameReader
from lps_driver.core.packets import PacketDecoder
from lps_driver.emulator.main import parse_arguments
from lps_driver.emulator.radio import DeviceClock
from lps_driver.emulator.sniffer_node import BOOT_BANNER, SnifferNodeEmulator
from lps_driver.emulator.timeline import Lateness, paced
from uwb_common.core.signals import SignalRequest


def read_port_until(fd: int, complete, timeout_s: float = 5.0) -> bytes:
    """What the node writes, read until `complete(data)`: the pty hands it over in pieces, and late."""
    data = b""
    deadline = time.monotonic() + timeout_s
    while not complete(data):
        remaining_s = deadline - time.monotonic()
        if remaining_s <= 0 or not select.select([fd], [], [], remaining_s)[0]:
            raise AssertionError(f"timed out waiting for the node's output; got {data!r}")
        data += os.read(fd, 65536)
    return data


def emit_until_binary(node, receptions, timeout_s: float = 5.0):
    """Emit receptions until one goes out as a binary frame (the host's `b` reaches the node late)."""
    deadline = time.monotonic() + timeout_s
    for reception in receptions:
        if node.emit(reception):
            return reception
        if time.monotonic() > deadline:
            break
        time.sleep(0.001)
    raise AssertionError("the node never switched to binary")


def test_node_prints_banner_then_text_until_the_host_sends_b(device, make_world):
    port = os.open(device.link_path, os.O_RDWR | os.O_NOCTTY)
    try:
        node = SnifferNodeEmulator(device)
        receptions = make_world("tdoa2").receptions(10.0)
        node.emit(next(receptions))
        text = read_port_until(port, lambda data: data.endswith(b"\r\n") and b"From " in data)
        assert text.startswith(BOOT_BANNER)
        assert b"From 00 to ff @" in text
        os.write(port, b"b")
        sent = emit_until_binary(node, receptions)
        binary = read_port_until(port, lambda data: data.endswith(sent.sniffer_frame()))
        # What follows the frame on a live port lets the reader decide it (see core/frames.py).
        (frame,) = FrameReader().feed(binary + bytes(FRAME_OVERHEAD + MAX_PAYLOAD_SIZE))
        assert frame.source_id == sent.anchor_id
    finally:
        os.close(port)


def test_tdoa2_anchors_each_send_at_the_tdma_rate(make_world):
    receptions = list(make_world("tdoa2").receptions(1.0))
    per_anchor = {a: sum(r.anchor_id == a for r in receptions) for a in range(8)}
    assert all(59 <= count <= 60 for count in per_anchor.values())  # 2^30 ticks per frame: 59.5 Hz


def test_tdoa3_anchors_send_at_400_over_n_hz_with_jitter(make_world):
    receptions = list(make_world("tdoa3").receptions(2.0))
    per_anchor = [sum(r.anchor_id == a for r in receptions) / 2.0 for a in range(8)]
    assert all(45 <= rate <= 55 for rate in per_anchor)  # 8 anchors: 400/8 = 50 Hz
    anchor_0 = [r.time_s for r in receptions if r.anchor_id == 0]
    intervals_s = [b - a for a, b in itertools.pairwise(anchor_0)]
    assert 0.015 <= min(intervals_s) < 0.017 and 0.023 < max(intervals_s) <= 0.025  # 20 ms ± 5 ms


def test_every_emitted_packet_decodes(make_world):
    decoder = PacketDecoder()
    for reception in make_world("tdoa3", seed=3).receptions(0.5):
        (frame,) = FrameReader().feed(reception.sniffer_frame())
        assert decoder.decode(frame) is not None
    assert not decoder.stats.malformed


def test_device_clock_inverts_its_drifting_time_base():
    clock = DeviceClock(offset_ticks=123_456_789, offset_ppm=-17.0, drift_ppm_per_s=0.3)
    for time_s in (0.0, 0.5, 10.0, 60.0):
        assert abs(clock.time_s(clock.ticks(time_s)) - time_s) < 1e-12
    assert clock.rate_ppm(10.0) == pytest.approx(-14.0)


@pytest.mark.parametrize(("option", "value", "reason"), [
    ("--nlos", "3", "expected ID:METRES such as 3:0.5, got '3'"),
    ("--packet-loss", "1.5", "a probability lies in [0, 1], got 1.5"),
])
def test_bad_option_is_refused_naming_the_problem(option, value, reason, capsys):
    with pytest.raises(SystemExit):
        parse_arguments(["--link", "lps", "--anchors", "anchors.yaml", option, value])
    assert reason in capsys.readouterr().err


def test_paced_drops_what_it_could_only_play_too_late_and_counts_it():
    """A machine that stalls (here: the consumer sleeps 0.3 s on the first item) plays what is
    within max_late_s late and drops what is beyond, so the timeline ends on schedule."""
    lateness = Lateness()
    start_s = time.time()
    played = []
    for item in paced(range(30), lambda k: 0.02 * k, start_s, SignalRequest(), lateness, max_late_s=0.1):
        played.append(item)
        if item == 0:
            time.sleep(0.3)
    assert played[0] == 0 and 1 not in played and 29 in played  # item 1 was due 0.28 s before it could go
    assert lateness.dropped == 30 - len(played) > 0 and lateness.given == 30
    assert lateness.largest_s <= 0.1 + 0.05
