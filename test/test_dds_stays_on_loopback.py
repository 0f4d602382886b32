"""No DDS (RTPS) packet leaves loopback while nodes discover each other and exchange data.

A raw AF_PACKET socket sees every frame in and out of every interface. The test counts RTPS
datagrams per interface during a real exchange: some on `lo` (proving the capture works),
none anywhere else. Raw sockets need root (as CI and developer sessions run); elsewhere the
test is skipped with that reason.
"""

import socket
import struct
import threading
import time
from collections import Counter

import pytest

from uwb_common.ros.qos import LATCHED
from uwb_tdoa_msgs.msg import AnchorArray

ETH_P_ALL = 0x0003
RTPS_MAGIC = b"RTPS"


def udp_payload(frame: bytes) -> bytes | None:
    """The UDP payload of an Ethernet frame carrying IPv4 or IPv6, else None."""
    if len(frame) < 14:
        return None
    ethertype = struct.unpack("!H", frame[12:14])[0]
    if ethertype == 0x0800 and len(frame) >= 34 and frame[23] == socket.IPPROTO_UDP:
        header_length = (frame[14] & 0x0F) * 4
        return frame[14 + header_length + 8:]
    if ethertype == 0x86DD and len(frame) >= 62 and frame[20] == socket.IPPROTO_UDP:
        return frame[14 + 40 + 8:]
    return None


class RtpsCapture(threading.Thread):
    def __init__(self) -> None:
        super().__init__(daemon=True)
        self.socket = socket.socket(socket.AF_PACKET, socket.SOCK_RAW, socket.htons(ETH_P_ALL))
        self.socket.settimeout(0.1)
        self.rtps_by_interface: Counter[str] = Counter()
        self._stopping = threading.Event()

    def run(self) -> None:
        while not self._stopping.is_set():
            try:
                frame, (interface, *_rest) = self.socket.recvfrom(65535)
            except TimeoutError:
                continue
            payload = udp_payload(frame)
            if payload is not None and payload.startswith(RTPS_MAGIC):
                self.rtps_by_interface[interface] += 1

    def stop(self) -> Counter[str]:
        self._stopping.set()
        self.join()
        self.socket.close()
        return self.rtps_by_interface


@pytest.fixture
def rtps_capture():
    try:
        capture = RtpsCapture()
    except PermissionError:
        pytest.skip("capturing packets needs a raw socket (root)")
    capture.start()
    yield capture
    if capture.is_alive():
        capture.stop()


def test_discovery_and_data_stay_on_loopback(rtps_capture, launch_node, ros_probe, config_dir):
    launch_node("uwb_common", "anchor_publisher", params_files=[config_dir / "anchor_publisher.yaml"])
    ros_probe.collect(AnchorArray, "anchors", LATCHED, count=1, timeout_s=10)
    time.sleep(1.0)  # a few more discovery announcements
    counts = rtps_capture.stop()
    assert counts["lo"] > 0, "capture saw no RTPS at all: it cannot tell where DDS went"
    off_loopback = {interface: n for interface, n in counts.items() if interface != "lo"}
    assert off_loopback == {}, f"DDS packets left loopback: {off_loopback}"
