"""DDS stays on loopback: no RTPS packet leaves `lo`, and no DDS socket listens off 127.0.0.1.

Packets: a raw AF_PACKET socket sees every frame in and out of every interface. The test counts
RTPS datagrams per interface during a real exchange: some on `lo` (proving the capture works),
none anywhere else. Raw sockets need root (as CI and developer sessions run); elsewhere the
test is skipped with that reason.

Sockets: the inet sockets a process owns are its /proc/<pid>/fd socket inodes looked up in
/proc/net/{udp,udp6,tcp,tcp6}. Unbound sockets are in none of these tables (Fast DDS keeps
three unbound UDP sockets it opened to read MAC addresses); with no port they cannot receive.
"""

from __future__ import annotations

import dataclasses
import ipaddress
import os
import pathlib
import socket
import struct
import threading
import time
from collections import Counter

import pytest

from uwb_common.ros.qos import LATCHED
from uwb_common.testing import RosProbe
from uwb_tdoa_msgs.msg import AnchorArray

ETH_P_ALL = 0x0003
RTPS_MAGIC = b"RTPS"
LOOPBACK = ipaddress.ip_address("127.0.0.1")
ANY_IPV4 = ipaddress.ip_address("0.0.0.0")
INET_TABLES = ("udp", "udp6", "tcp", "tcp6")


def udp_datagram(frame: bytes) -> tuple[ipaddress.IPv4Address | ipaddress.IPv6Address, bytes] | None:
    """(destination address, UDP payload) of an Ethernet frame carrying IPv4 or IPv6, else None."""
    if len(frame) < 14:
        return None
    ethertype = struct.unpack("!H", frame[12:14])[0]
    if ethertype == 0x0800 and len(frame) >= 34 and frame[23] == socket.IPPROTO_UDP:
        header_length = (frame[14] & 0x0F) * 4
        return ipaddress.ip_address(frame[30:34]), frame[14 + header_length + 8:]
    if ethertype == 0x86DD and len(frame) >= 62 and frame[20] == socket.IPPROTO_UDP:
        return ipaddress.ip_address(frame[38:54]), frame[14 + 40 + 8:]
    return None


class RtpsCapture(threading.Thread):
    def __init__(self) -> None:
        super().__init__(daemon=True)
        self.socket = socket.socket(socket.AF_PACKET, socket.SOCK_RAW, socket.htons(ETH_P_ALL))
        self.socket.settimeout(0.1)
        self.rtps_by_interface: Counter[str] = Counter()
        self.rtps_destinations: set[ipaddress.IPv4Address | ipaddress.IPv6Address] = set()
        self._stopping = threading.Event()

    def run(self) -> None:
        while not self._stopping.is_set():
            try:
                frame, (interface, *_rest) = self.socket.recvfrom(65535)
            except TimeoutError:
                continue
            datagram = udp_datagram(frame)
            if datagram is not None and datagram[1].startswith(RTPS_MAGIC):
                self.rtps_by_interface[interface] += 1
                self.rtps_destinations.add(datagram[0])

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
    # Datagrams to the machine's own interface addresses also run over `lo`. Peers announce
    # such locators (rmw_fastrtps's own transport does), and Fast DDS sends to 127.0.0.1 instead.
    assert rtps_capture.rtps_destinations == {LOOPBACK}, f"DDS sent to {rtps_capture.rtps_destinations}"



@dataclasses.dataclass(frozen=True)
class InetSocket:
    protocol: str  # its /proc/net table: udp, udp6, tcp or tcp6
    address: ipaddress.IPv4Address | ipaddress.IPv6Address
    port: int
    unread_bytes: int  # rx_queue: received and not yet read by the process
    inode: int


def bound_inet_sockets() -> list[InetSocket]:
    """Every bound UDP/TCP socket (IPv4 and IPv6) in this network namespace."""
    sockets = []
    for protocol in INET_TABLES:
        for line in pathlib.Path(f"/proc/net/{protocol}").read_text().splitlines()[1:]:
            fields = line.split()
            hex_address, hex_port = fields[1].split(":")
            # Each 32-bit word of the address is printed as a native-endian hex number.
            words = [int(hex_address[i:i + 8], 16) for i in range(0, len(hex_address), 8)]
            address = ipaddress.ip_address(b"".join(struct.pack("=I", word) for word in words))
            unread_bytes = int(fields[4].split(":")[1], 16)
            sockets.append(InetSocket(protocol, address, int(hex_port, 16), unread_bytes, int(fields[9])))
    return sockets


def socket_inodes_of(pid: int) -> set[int]:
    inodes = set()
    for fd in os.listdir(f"/proc/{pid}/fd"):
        try:
            target = os.readlink(f"/proc/{pid}/fd/{fd}")
        except FileNotFoundError:  # closed meanwhile
            continue
        if target.startswith("socket:["):
            inodes.add(int(target[len("socket:["):-1]))
    return inodes


def inet_sockets_of(pid: int) -> list[InetSocket]:
    inodes = socket_inodes_of(pid)
    return [s for s in bound_inet_sockets() if s.inode in inodes]


def host_addresses() -> set[ipaddress.IPv4Address]:
    """This machine's own IPv4 addresses (the kernel's local routing table)."""
    addresses, last = set(), None
    for line in pathlib.Path("/proc/net/fib_trie").read_text().splitlines():
        if "|--" in line:
            last = line.split("|--")[1].strip()
        elif "/32 host LOCAL" in line and last is not None:
            addresses.add(ipaddress.ip_address(last))
    return addresses


def ephemeral_ports() -> range:
    low, high = map(int, pathlib.Path("/proc/sys/net/ipv4/ip_local_port_range").read_text().split())
    return range(low, high + 1)


def dds_unicast_port_pairs(domain_id: int, participant_ids: int = 32) -> list[set[int]]:
    """Per participant id p, the well-known ports (RTPS 9.6.1.1) a participant of `domain_id`
    listens on and announces: unicast discovery (7400 + 250 d + 10 + 2 p) and user data (+1)."""
    base = 7400 + 250 * domain_id
    return [{base + 10 + 2 * participant, base + 11 + 2 * participant} for participant in range(participant_ids)]


def datagram_stays_unread(udp_socket: InetSocket, settle_s: float = 0.5) -> bool:
    """Send the socket one datagram over loopback: True when it still waits unread `settle_s` later."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sender:
        sender.sendto(b"not RTPS: nobody should read this", (str(LOOPBACK), udp_socket.port))
    time.sleep(settle_s)
    return any(s.inode == udp_socket.inode and s.unread_bytes > 0 for s in bound_inet_sockets())


def assert_dds_sockets_on_loopback(owner: str, sockets: list[InetSocket], domain_id: int) -> None:
    on_loopback = {s.port for s in sockets if s.address == LOOPBACK and s.protocol == "udp"}
    assert any(ports <= on_loopback for ports in dds_unicast_port_pairs(domain_id)), (
        f"{owner}: DDS does not listen on 127.0.0.1 in domain {domain_id} (is the profile applied?): {sockets}")
    off_loopback = [s for s in sockets if s.address != LOOPBACK]
    # The only exceptions, and exactly these: with ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
    # rmw_fastrtps appends a UDPv4 transport of its own, without an allowlist, after the profile's.
    # Its listening sockets fail to bind (the profile's transport holds those ports on 127.0.0.1),
    # but its output channel opens send sockets on ephemeral ports: one on 0.0.0.0 and one on each
    # interface address (to pick the interface of multicast sends, which LOCALHOST has none of).
    # Fast DDS never reads a send socket.
    for s in off_loopback:
        assert s.protocol == "udp" and s.port in ephemeral_ports(), f"{owner}: DDS listens off loopback: {s}"
        assert s.address == ANY_IPV4 or s.address in host_addresses(), f"{owner}: unexpected socket {s}"
    addresses = [s.address for s in off_loopback]
    assert len(addresses) == len(set(addresses)), f"{owner}: more than one send socket per address: {off_loopback}"
    for s in off_loopback:
        if s.address == ANY_IPV4:
            assert datagram_stays_unread(s), f"{owner}: the process reads what reaches {s}: it listens on the network"


def test_dds_sockets_of_a_node_and_the_probe_listen_on_loopback_only(launch_node, config_dir):
    domain_id = int(os.environ["ROS_DOMAIN_ID"])
    before_probe = socket_inodes_of(os.getpid())
    probe = RosProbe()
    try:
        node = launch_node("uwb_common", "anchor_publisher", params_files=[config_dir / "anchor_publisher.yaml"])
        # Data received: both participants discovered each other and opened their send resources.
        probe.collect(AnchorArray, "anchors", LATCHED, count=1, timeout_s=10)
        probe_sockets = [s for s in inet_sockets_of(os.getpid()) if s.inode not in before_probe]
        assert_dds_sockets_on_loopback("anchor_publisher", inet_sockets_of(node.pid), domain_id)
        assert_dds_sockets_on_loopback("test probe", probe_sockets, domain_id)
    finally:
        probe.close()
