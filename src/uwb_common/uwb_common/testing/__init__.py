"""pytest harness for ROS tests: a private loopback DDS domain, node processes, a probe node.

Enable it from a conftest.py with `pytest_plugins = ["uwb_common.testing.plugin"]`.
"""

from uwb_common.processes import NodeProcess, executable_path
from uwb_common.testing.probe import RosProbe
from uwb_common.testing.ros2_cli import ros2_command

__all__ = ["NodeProcess", "RosProbe", "executable_path", "ros2_command"]
