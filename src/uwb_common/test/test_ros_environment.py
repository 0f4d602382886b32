"""Loopback-only DDS and private domains, settled before rclpy runs."""

import os
import subprocess
import sys

import pytest

from uwb_common.core.ros_environment import (
    LoopbackRequiredError,
    claim_private_domain,
    enforce_loopback_environment,
    require_loopback,
)


def test_enforce_sets_localhost_range_and_private_domain():
    environ = {"ROS_AUTOMATIC_DISCOVERY_RANGE": "SUBNET", "ROS_STATIC_PEERS": "10.0.0.1"}
    domain_id = enforce_loopback_environment(environ)
    assert environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST"
    assert environ["ROS_DOMAIN_ID"] == str(domain_id) != "0"
    assert "ROS_STATIC_PEERS" not in environ


@pytest.mark.parametrize("environ", [{}, {"ROS_AUTOMATIC_DISCOVERY_RANGE": "SUBNET"}])
def test_require_loopback_fails_loudly_otherwise(environ):
    with pytest.raises(LoopbackRequiredError, match="DDS discovery would leave this machine"):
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
