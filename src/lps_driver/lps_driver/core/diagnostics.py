"""Driver health as plain status reports; the node turns them into diagnostic_msgs/DiagnosticArray.

Each report is named `<node>: <part>` (diagnostic_updater's convention) after the node's fully
qualified name, so that several drivers (one per agent's namespace) on one /diagnostics stay apart."""

from __future__ import annotations

from lps_driver.core.imu_stream import ImuStreamStats
from lps_driver.core.serial_link import LinkStats
from lps_driver.core.sniffer_pipeline import PipelineHealth
from uwb_common.core.status import ERROR, OK, WARN, StatusReport


def link_report(node: str, port: str, link: LinkStats) -> StatusReport:
    values = {"port": port, "connected": str(link.connected), "connects": str(link.connects),
              "disconnects": str(link.disconnects), "bytes read": str(link.bytes_read), "last error": link.last_error}
    if link.connected:
        message = "connected" if link.disconnects == 0 else f"connected again after {link.disconnects} disconnect(s)"
        return StatusReport(f"{node}: serial link", OK, message, values)
    return StatusReport(f"{node}: serial link", ERROR, f"device not available, retrying: {link.last_error}", values)


def sniffer_report(node: str, health: PipelineHealth, connected: bool) -> StatusReport:
    values = {
        "frame rate (Hz)": f"{health.frame_rate_hz:.1f}", "tdoa rate (Hz)": f"{health.tdoa_rate_hz:.1f}",
        "frames": str(health.frames), "resyncs": str(health.resyncs), "bytes skipped": str(health.bytes_skipped),
        "sniffer clock drift vs host (ppm)": _ppm(health.sniffer_drift_ppm),
        "timestamps off the host-clock fit": str(health.clock_readings_ignored),
        "frames read late (host stalled)": str(health.clock_readings_delayed),
        "sniffer clock restarts": str(health.clock_restarts),
        "last malformed packet": health.last_malformed,
    }
    # One key per reason, a fixed set: the detail of a malformed packet goes in "last malformed packet".
    values.update({f"malformed: {reason}": str(count) for reason, count in health.malformed.items()})
    values.update({f"rejected: {reason}": str(count) for reason, count in health.rejections.items()})
    if connected and health.frame_rate_hz == 0.0:
        return StatusReport(f"{node}: sniffer", WARN,
                            "connected but no frames: is the node in sniffer mode and are anchors powered?", values)
    if health.frame_rate_hz > 0.0 and health.tdoa_rate_hz == 0.0:
        return StatusReport(f"{node}: sniffer", WARN, "frames arrive but no TDOA is computed", values)
    return StatusReport(f"{node}: sniffer", OK, f"{health.tdoa_rate_hz:.0f} TDOA/s", values)


def anchor_reports(node: str, health: PipelineHealth, silent_timeout_s: float) -> list[StatusReport]:
    reports = []
    for anchor_id, anchor in health.anchors.items():
        values = {"packet rate (Hz)": f"{anchor.packet_rate_hz:.1f}", "silent for (s)": f"{anchor.silent_for_s:.1f}",
                  "clock offset (ppm)": _ppm(anchor.clock_offset_ppm)}
        silent = anchor.silent_for_s > silent_timeout_s
        reports.append(StatusReport(
            f"{node}: anchor {anchor_id}", WARN if silent else OK,
            f"silent for {anchor.silent_for_s:.1f} s" if silent else f"{anchor.packet_rate_hz:.1f} packets/s", values))
    return reports


def imu_report(node: str, stats: ImuStreamStats | None, rate_hz: float) -> StatusReport:
    if stats is None:
        return StatusReport(f"{node}: imu", OK, "imu_source is none: another node provides the IMU")
    values = {"rate (Hz)": f"{rate_hz:.1f}", "samples": str(stats.samples), "bus errors": str(stats.bus_errors),
              "last error": stats.last_error}
    if rate_hz == 0.0:
        return StatusReport(f"{node}: imu", ERROR, "no IMU samples", values)
    return StatusReport(f"{node}: imu", OK, f"{rate_hz:.0f} samples/s", values)


def _ppm(value: float | None) -> str:
    return "unknown" if value is None else f"{value:.2f}"
