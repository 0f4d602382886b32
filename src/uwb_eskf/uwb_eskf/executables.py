"""uwb_eskf's console scripts (setup.py), each a `uwb_common.executable.Program`."""

from uwb_common.executable import Program

replay = Program("uwb_eskf.replay:main")
eskf_node = Program("uwb_eskf.ros.eskf_node:main")
