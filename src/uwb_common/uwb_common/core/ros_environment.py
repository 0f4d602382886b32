"""Keep DDS on loopback and give every test, benchmark or demo process its own domain.

Fast DDS otherwise multicasts discovery out of every interface. Nothing here imports rclpy:
the environment must be settled before rclpy (or a child process) creates a DDS participant.
"""

from __future__ import annotations

import contextlib
import functools
import os
from collections.abc import MutableMapping

import domain_coordinator

DISCOVERY_RANGE_VARIABLE = "ROS_AUTOMATIC_DISCOVERY_RANGE"
LOOPBACK_RANGE = "LOCALHOST"


class LoopbackRequiredError(RuntimeError):
    """DDS would leave this machine: ROS_AUTOMATIC_DISCOVERY_RANGE is not LOCALHOST."""


_held_domain = contextlib.ExitStack()  # closed only when the process exits


@functools.cache
def claim_private_domain() -> int:
    """Reserve a ROS_DOMAIN_ID (1..100) no other cooperating process on this machine holds.

    ROS's own domain_coordinator reserves it (a port bound per id, the way ros2's launch_testing
    does) for the rest of this process's life, so parallel test runs never see each other.
    """
    return _held_domain.enter_context(domain_coordinator.domain_id())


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
