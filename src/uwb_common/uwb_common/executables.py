"""uwb_common's console scripts (setup.py), each a `uwb_common.executable.Program`."""

from uwb_common.executable import Program

anchor_publisher = Program("uwb_common.ros.anchor_publisher_node:main")
