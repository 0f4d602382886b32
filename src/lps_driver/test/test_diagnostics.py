"""Diagnostics say what is wrong: device gone, no frames, an anchor silent, no IMU."""

from lps_driver.core.diagnostics import anchor_reports, imu_report, link_report, sniffer_report
from lps_driver.core.imu_stream import ImuStreamStats
from lps_driver.core.serial_link import LinkStats
from lps_driver.core.sniffer_pipeline import AnchorHealth, PipelineHealth, SnifferPipeline
from lps_driver.emulator.packets import encode_frame, encode_tdoa2
from uwb_common.core.status import ERROR, OK, WARN

NODE = "/agent_0/lps_driver_node"  # the reports' names start with the node's fully qualified name


def health(frame_rate_hz=400.0, tdoa_rate_hz=390.0, anchors=None) -> PipelineHealth:
    return PipelineHealth(interval_s=1.0, frame_rate_hz=frame_rate_hz, tdoa_rate_hz=tdoa_rate_hz, frames=4000,
                          resyncs=3, bytes_skipped=120, malformed={}, rejections={}, sniffer_drift_ppm=12.0,
                          clock_readings_ignored=0, clock_readings_delayed=0, clock_restarts=0,
                          anchors=anchors or {})


def test_vanished_device_is_an_error_naming_the_cause():
    report = link_report(NODE, "/dev/ttyACM0", LinkStats(connected=False, connects=1, disconnects=1,
                                                          last_error="open /dev/ttyACM0: no such file"))
    assert report.level == ERROR
    assert "no such file" in report.message


def test_reconnection_is_reported_with_the_number_of_disconnects():
    report = link_report(NODE, "/dev/ttyACM0", LinkStats(connected=True, connects=3, disconnects=2))
    assert (report.level, report.message) == (OK, "connected again after 2 disconnect(s)")


def test_connected_without_frames_warns_about_sniffer_mode():
    report = sniffer_report(NODE, health(frame_rate_hz=0.0, tdoa_rate_hz=0.0), connected=True)
    assert report.level == WARN
    assert "sniffer mode" in report.message


def test_silent_anchor_is_a_warning_with_its_silence():
    anchors = {3: AnchorHealth(packet_rate_hz=0.0, clock_offset_ppm=4.2, silent_for_s=2.5),
               4: AnchorHealth(packet_rate_hz=50.0, clock_offset_ppm=-3.0, silent_for_s=0.01)}
    reports = {r.name: r for r in anchor_reports(NODE, health(anchors=anchors), silent_timeout_s=1.0)}
    assert reports["/agent_0/lps_driver_node: anchor 3"].level == WARN
    assert reports["/agent_0/lps_driver_node: anchor 3"].message == "silent for 2.5 s"
    assert reports["/agent_0/lps_driver_node: anchor 4"].level == OK
    assert reports["/agent_0/lps_driver_node: anchor 4"].values["clock offset (ppm)"] == "-3.00"


def test_imu_without_samples_is_an_error():
    assert imu_report(NODE, ImuStreamStats(samples=0), rate_hz=0.0).level == ERROR


def test_imu_source_none_is_fine_without_samples():
    report = imu_report(NODE, None, rate_hz=0.0)
    assert (report.level, report.message) == (OK, "imu_source is none: another node provides the IMU")


def test_sniffer_report_keys_stay_the_same_whatever_the_malformed_packets_were():
    quiet, fed = SnifferPipeline(), SnifferPipeline()
    for size in (20, 56):
        fed.feed(encode_frame(0, 1, 0xFF, encode_tdoa2(1, 1, 1, {})[:size]), 100.0)
    quiet_values = sniffer_report(NODE, quiet.health(100.0), connected=True).values
    fed_values = sniffer_report(NODE, fed.health(100.0), connected=True).values
    assert fed_values.keys() == quiet_values.keys()
    assert fed_values["malformed: TDoA2 packet of the wrong length"] == "2"
    assert fed_values["last malformed packet"].startswith("TDoA2 packet of 56 bytes")
