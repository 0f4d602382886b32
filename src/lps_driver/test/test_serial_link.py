"""The serial link streams a real pty, sends only `b`, and survives the device vanishing."""

import time

import pytest

from lps_driver.core.serial_link import SerialLink
from lps_driver.emulator.pty_device import PtyDevice


def wait_for(condition, timeout_s: float = 5.0) -> None:
    deadline = time.monotonic() + timeout_s
    while not condition():
        if time.monotonic() > deadline:
            raise AssertionError("timed out")
        time.sleep(0.01)


@pytest.fixture
def link_to(request):
    links = []

    def start(path, received):
        link = SerialLink(str(path), lambda chunk, _: received.extend(chunk), backoff_initial_s=0.02,
                          backoff_max_s=0.1)
        link.start()
        links.append(link)
        return link

    yield start
    for link in links:
        link.stop()


def test_link_sends_exactly_b_when_it_opens(device, link_to):
    link_to(device.link_path, bytearray())
    sent = bytearray()
    wait_for(lambda: sent.extend(device.read_from_host()) or sent)  # the pty may pass it on late
    time.sleep(0.1)  # room for anything the link might send after it
    sent += device.read_from_host()
    assert bytes(sent) == b"b"


def test_link_delivers_the_bytes_the_device_writes(device, link_to):
    received = bytearray()
    link = link_to(device.link_path, received)
    wait_for(lambda: link.stats.connected)
    device.write(bytes(range(256)) * 4)
    wait_for(lambda: len(received) == 1024)
    assert bytes(received) == bytes(range(256)) * 4


def test_link_reconnects_after_unplug_and_replug(device, link_to):
    received = bytearray()
    link = link_to(device.link_path, received)
    wait_for(lambda: link.stats.connected)
    device.unplug()
    wait_for(lambda: link.stats.disconnects == 1)
    device.replug()
    wait_for(lambda: link.stats.connects == 2 and link.stats.connected)
    device.write(b"after")
    wait_for(lambda: received.endswith(b"after"))


def test_link_keeps_retrying_until_the_port_appears(tmp_path, link_to):
    link = link_to(tmp_path / "later", bytearray())
    wait_for(lambda: "later" in link.stats.last_error)  # a failed attempt names the port
    assert not link.stats.connected
    device = PtyDevice(tmp_path / "later")
    try:
        wait_for(lambda: link.stats.connected)
    finally:
        device.close()


def test_second_reader_of_the_same_port_is_refused(device, link_to):
    first = link_to(device.link_path, bytearray())
    wait_for(lambda: first.stats.connected)
    second = link_to(device.link_path, bytearray())
    wait_for(lambda: "Could not exclusively lock" in second.stats.last_error)
    assert not second.stats.connected
