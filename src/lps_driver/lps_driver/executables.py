"""lps_driver's console scripts (setup.py), each a `uwb_common.executable.Program`."""

from uwb_common.executable import Program

lps_driver_node = Program("lps_driver.ros.lps_driver_node:main")
lps_emulator = Program("lps_driver.emulator.main:main")
