"""uwb_evaluation's console scripts (setup.py), each a `uwb_common.executable.Program`."""

from uwb_common.executable import Program

uwb_evaluate = Program("uwb_evaluation.evaluate_cli:main")
handheld_emulator = Program("uwb_evaluation.ros.handheld_emulator:main")
