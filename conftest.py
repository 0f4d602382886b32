"""Root conftest: every test process gets loopback-only DDS and a private ROS domain."""

pytest_plugins = ["uwb_common.testing.plugin"]
