"""Keep DDS on loopback and give every test, benchmark or demo process its own domain.

Fast DDS otherwise multicasts discovery out of every interface and listens on 0.0.0.0. Nothing
here imports rclpy: the environment must be settled before rclpy (or a child process) creates a
DDS participant.
"""

from __future__ import annotations

import contextlib
import functools
import os
import pathlib
from collections.abc import MutableMapping

import domain_coordinator

DISCOVERY_RANGE_VARIABLE = "ROS_AUTOMATIC_DISCOVERY_RANGE"
LOOPBACK_RANGE = "LOCALHOST"
# The name Fast DDS 2.x (ROS 2 Jazzy) reads; Fast DDS 3 renamed it FASTDDS_DEFAULT_PROFILES_FILE.
PROFILES_FILE_VARIABLE = "FASTRTPS_DEFAULT_PROFILES_FILE"
# Fast DDS turns a participant into a client of the servers named here, wherever they are.
DISCOVERY_SERVER_VARIABLE = "ROS_DISCOVERY_SERVER"


class LoopbackRequiredError(RuntimeError):
    """DDS would leave this machine or listen on the network."""


_held_domain = contextlib.ExitStack()  # closed only when the process exits


@functools.cache
def claim_private_domain() -> int:
    """Reserve a ROS_DOMAIN_ID (1..100) no other cooperating process on this machine holds.

    ROS's own domain_coordinator reserves it (a port bound per id, the way ros2's launch_testing
    does) for the rest of this process's life, so parallel test runs never see each other.
    """
    return _held_domain.enter_context(domain_coordinator.domain_id())


@functools.cache
def loopback_profile_path() -> pathlib.Path:
    """The installed Fast DDS profile (config/dds/fastdds_loopback.xml) that binds DDS to 127.0.0.1."""
    # Found the way ament_index finds a share directory (first prefix of AMENT_PREFIX_PATH), without
    # importing it: a core module loads nothing from ROS.
    relative = pathlib.Path("share", "uwb_common", "config", "dds", "fastdds_loopback.xml")
    prefixes = [pathlib.Path(prefix) for prefix in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if prefix]
    for prefix in prefixes:
        if (prefix / relative).is_file():
            return prefix / relative
    # Fast DDS only logs a profile file it cannot read, and DDS then listens on every interface.
    raise FileNotFoundError(f"the loopback DDS profile {relative} is in no AMENT_PREFIX_PATH prefix "
                            f"({', '.join(map(str, prefixes)) or 'none'}); build and source the workspace (env.sh)")


def enforce_loopback_environment(environ: MutableMapping[str, str] | None = None) -> int:
    """Force loopback-only discovery and transports and a private domain in `environ` (default os.environ).

    Returns the domain id. Call before rclpy.init() and before starting child processes,
    which inherit these variables.
    """
    environ = os.environ if environ is None else environ
    environ[DISCOVERY_RANGE_VARIABLE] = LOOPBACK_RANGE
    environ[PROFILES_FILE_VARIABLE] = str(loopback_profile_path())
    environ.pop("ROS_STATIC_PEERS", None)
    environ.pop(DISCOVERY_SERVER_VARIABLE, None)
    domain_id = claim_private_domain()
    environ["ROS_DOMAIN_ID"] = str(domain_id)
    return domain_id


def require_loopback(environ: MutableMapping[str, str] | None = None) -> None:
    """Fail loudly when DDS traffic could leave loopback or DDS would listen on the network."""
    environ = os.environ if environ is None else environ
    value = environ.get(DISCOVERY_RANGE_VARIABLE)
    if value != LOOPBACK_RANGE:
        raise LoopbackRequiredError(
            f"{DISCOVERY_RANGE_VARIABLE} is {value!r}, not {LOOPBACK_RANGE!r}: DDS discovery would leave "
            "this machine; source env.sh or call enforce_loopback_environment() first"
        )
    profile = environ.get(PROFILES_FILE_VARIABLE)
    # realpath: env.sh names the workspace's file, the installed share holds a link to it.
    if profile is None or os.path.realpath(profile) != os.path.realpath(loopback_profile_path()):
        raise LoopbackRequiredError(
            f"{PROFILES_FILE_VARIABLE} is {profile!r}, not {str(loopback_profile_path())!r}: DDS would listen "
            "on every interface; source env.sh or call enforce_loopback_environment() first"
        )
    if environ.get(DISCOVERY_SERVER_VARIABLE):
        raise LoopbackRequiredError(
            f"{DISCOVERY_SERVER_VARIABLE} is set: DDS would talk to a discovery server; "
            "call enforce_loopback_environment() first"
        )
