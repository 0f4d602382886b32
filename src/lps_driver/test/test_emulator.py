"""The emulator behaves like the node firmware and its radio world like TDoA2/TDoA3 anchors."""

import itertools
import os
import time

import pytest

from lps_driver.core.frames import FrameReader
from lps_driver.core.packets import PacketDecoder
from lps_driver.emulator.pty_device import PtyDevice
from lps_driver.emulator.radio import DeviceClock
from lps_driver.emulator.sniffer_node import BOOT_BANNER, SnifferNodeEmulator


@pytest.fixture
def device(tmp_path):
    device = PtyDevice(tmp_path / "ttyLPS")
    yield device
    device.close()


def read_port(fd: int) -> bytes:
    """Everything the node has written so far (the pty may hand it over in pieces)."""
    os.set_blocking(fd, False)
    data = b""
    time.sleep(0.05)
    while True:
        try:
            data += os.read(fd, 65536)
        except BlockingIOError:
            return data


def test_node_prints_banner_then_text_until_the_host_sends_b(device, make_world):
    port = os.open(device.link_path, os.O_RDWR | os.O_NOCTTY)
    try:
        node = SnifferNodeEmulator(device)
        receptions = make_world("tdoa2").receptions(0.1)
        node.emit(next(receptions))
        text = read_port(port)
        assert text.startswith(BOOT_BANNER)
        assert b"From 00 to ff @" in text
        os.write(port, b"b")
        assert node.emit(next(receptions)) is True
        (frame,) = FrameReader().feed(read_port(port))
        assert frame.source_id == 1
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
