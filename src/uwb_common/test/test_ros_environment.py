"""Loopback-only DDS and private domains, settled before rclpy runs."""

import os
import subprocess
import sys

import pytest

from uwb_common.core.ros_environment import (
    LoopbackRequiredError,
    claim_private_domain,
    enforce_loopback_environment,
    loopback_profile_path,
    require_loopback,
)


def test_enforce_sets_localhost_range_loopback_profile_and_private_domain():
    environ = {"ROS_AUTOMATIC_DISCOVERY_RANGE": "SUBNET", "ROS_STATIC_PEERS": "10.0.0.1",
               "ROS_DISCOVERY_SERVER": "10.0.0.2:11811", "FASTRTPS_DEFAULT_PROFILES_FILE": "/etc/robot.xml"}
    domain_id = enforce_loopback_environment(environ)
    assert environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST"
    assert environ["FASTRTPS_DEFAULT_PROFILES_FILE"] == str(loopback_profile_path())
    assert environ["ROS_DOMAIN_ID"] == str(domain_id) != "0"
    assert "ROS_STATIC_PEERS" not in environ
    assert "ROS_DISCOVERY_SERVER" not in environ
    require_loopback(environ)


@pytest.mark.parametrize("environ", [{}, {"ROS_AUTOMATIC_DISCOVERY_RANGE": "SUBNET"}])
def test_require_loopback_fails_loudly_otherwise(environ):
    with pytest.raises(LoopbackRequiredError, match="DDS discovery would leave this machine"):
        require_loopback(environ)


@pytest.mark.parametrize("profile", [None, "/etc/robot.xml"])
def test_require_loopback_fails_loudly_without_the_loopback_profile(profile):
    environ = {"ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}
    if profile is not None:
        environ["FASTRTPS_DEFAULT_PROFILES_FILE"] = profile
    with pytest.raises(LoopbackRequiredError, match="DDS would listen on every interface"):
        require_loopback(environ)


def test_require_loopback_accepts_the_workspace_profile_env_sh_names(config_dir):
    # The installed share holds a link to this file (symlink install), so both name one profile.
    require_loopback({"ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST",
                      "FASTRTPS_DEFAULT_PROFILES_FILE": str(config_dir / "dds" / "fastdds_loopback.xml")})


def test_require_loopback_fails_loudly_with_a_discovery_server():
    environ = {"ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST",
               "FASTRTPS_DEFAULT_PROFILES_FILE": str(loopback_profile_path()),
               "ROS_DISCOVERY_SERVER": "10.0.0.2:11811"}
    with pytest.raises(LoopbackRequiredError, match="discovery server"):
        require_loopback(environ)


def test_this_test_process_runs_on_loopback_with_its_claimed_domain():
    require_loopback()
    assert os.environ["ROS_DOMAIN_ID"] == str(claim_private_domain())


def test_another_process_gets_a_different_domain():
    mine = claim_private_domain()
    theirs = subprocess.run(
        [sys.executable, "-c", "from uwb_common.core.ros_environment import claim_private_domain as c; print(c())"],
        capture_output=True, text=True, check=True,
    ).stdout.split()[-1]
    assert int(theirs) != mine
