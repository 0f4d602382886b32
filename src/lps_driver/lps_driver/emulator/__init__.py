"""A Loco Positioning node in sniffer mode on a pseudo-terminal, with the truth it used.

Shipped as the `lps_emulator` program (tests and demos run the driver against it) plus an
LSM9DS1 register model that stands in for the I2C bus in tests.
"""
