"""uwb_placement's console scripts (setup.py), each a `uwb_common.executable.Program`."""

from uwb_common.executable import Program

placement = Program("uwb_placement.cli:main")
placement_node = Program("uwb_placement.ros.placement_node:main")
placement_client = Program("uwb_placement.ros.planner_client:main")
