"""uwb_bag's console scripts (setup.py), each a `uwb_common.executable.Program`."""

from uwb_common.executable import Program

play = Program("uwb_bag.ros.play:main")
record = Program("uwb_bag.ros.record:main")
