"""Keep DDS on loopback and give every test, benchmark or demo process its own domain.

Fast DDS otherwise multicasts discovery out of every interface. Nothing here imports rclpy:
the environment must be settled before rclpy (or a child process) creates a DDS participant.
"""

from __future__ import annotations

import fcntl
import os
import tempfile
from collections.abc import MutableMapping

DISCOVERY_RANGE_VARIABLE = "ROS_AUTOMATIC_DISCOVERY_RANGE"
LOOPBACK_RANGE = "LOCALHOST"
# Fast DDS derives UDP ports from the domain id; ids up to 232 are valid. 0 is everyone's
# default, so private domains start above it.
PRIVATE_DOMAIN_IDS = range(1, 233)

_claimed: dict[int, int] = {}  # domain id -> fd of its lock file, held for the process lifetime


class LoopbackRequiredError(RuntimeError):
    """DDS would leave this machine: ROS_AUTOMATIC_DISCOVERY_RANGE is not LOCALHOST."""


def claim_private_domain() -> int:
    """Reserve a ROS_DOMAIN_ID no other cooperating process on this machine holds.

    Reservation is an exclusive flock on a file per id, released when the process exits, so
    parallel test runs (pytest-xdist workers, two CI jobs) never see each other.
    """
    if _claimed:
        return next(iter(_claimed))
    start = os.getpid() % len(PRIVATE_DOMAIN_IDS)
    for offset in range(len(PRIVATE_DOMAIN_IDS)):
        domain_id = PRIVATE_DOMAIN_IDS[(start + offset) % len(PRIVATE_DOMAIN_IDS)]
        lock_path = os.path.join(tempfile.gettempdir(), f"uwb_ros_domain_{domain_id}.lock")
        fd = os.open(lock_path, os.O_CREAT | os.O_RDWR, 0o666)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(fd)
            continue
        _claimed[domain_id] = fd
        return domain_id
    raise RuntimeError("every private ROS domain id is held by another process on this machine")


def enforce_loopback_environment(environ: MutableMapping[str, str] | None = None) -> int:
    """Force loopback-only discovery and a private domain in `environ` (default os.environ).

    Returns the domain id. Call before rclpy.init() and before starting child processes,
    which inherit both variables.
    """
    environ = os.environ if environ is None else environ
    environ[DISCOVERY_RANGE_VARIABLE] = LOOPBACK_RANGE
    environ.pop("ROS_STATIC_PEERS", None)
    domain_id = claim_private_domain()
    environ["ROS_DOMAIN_ID"] = str(domain_id)
    return domain_id


def require_loopback(environ: MutableMapping[str, str] | None = None) -> None:
    """Fail loudly when DDS traffic could leave loopback."""
    environ = os.environ if environ is None else environ
    value = environ.get(DISCOVERY_RANGE_VARIABLE)
    if value != LOOPBACK_RANGE:
        raise LoopbackRequiredError(
            f"{DISCOVERY_RANGE_VARIABLE} is {value!r}, not {LOOPBACK_RANGE!r}: DDS discovery would leave "
            "this machine; source env.sh or call enforce_loopback_environment() first"
        )
