"""DW1000 clock facts shared by the decoders, the TDOA engine, the time mapping and the emulator."""

TICK_FREQUENCY_HZ = 499.2e6 * 128  # 63.8976 GHz: one tick is 15.65 ps
SPEED_OF_LIGHT_M_S = 299_792_458.0
METRES_PER_TICK = SPEED_OF_LIGHT_M_S / TICK_FREQUENCY_HZ  # 4.69 mm

# Bitcraze anchors leave the DW1000 antenna delay uncalibrated: their TX/RX timestamps are
# raw, and the times of flight they report carry the TX plus RX antenna delay, 154.6 m
# worth (the firmware's ANTENNA_OFFSET). In the TDOA the delays cancel; a distance needs
# the offset removed.
ANTENNA_OFFSET_M = 154.6

SNIFFER_TIMESTAMP_BITS = 40  # the sniffer's RX timestamps wrap after 2^40 ticks (17.2 s)
ANCHOR_TIMESTAMP_BITS = 32  # anchor packets carry the low 32 bits only (wrap 67 ms)
ANCHOR_TIMESTAMP_MODULUS = 1 << ANCHOR_TIMESTAMP_BITS


def unwrap_near(wrapped_ticks: int, expected_ticks: float, bits: int = ANCHOR_TIMESTAMP_BITS) -> int:
    """The value congruent to `wrapped_ticks` modulo 2^bits that lies closest to `expected_ticks`.

    Resolves the wrap of a truncated interval when another clock says roughly how long it was.
    """
    modulus = 1 << bits
    wraps = round((expected_ticks - (wrapped_ticks % modulus)) / modulus)
    return (wrapped_ticks % modulus) + wraps * modulus
