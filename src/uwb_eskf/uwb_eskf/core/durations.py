"""Intervals summed from IMU stamps, and when they reach a period.

Stamps at Unix time carry float64 rounding (0.24 µs at 2026's epoch seconds): two 5 ms
intervals sum to 10 ms less a rounding, or more. Where a sum of intervals closes a period
(the covariance's, a rest block's), the sample that closes it must not be chance: it
cascaded through the gate into the whole estimate (an emulated walk's RMSE spread 0.49-0.68 m
under 0.2 ms of TDOA stamp jitter, 0.56-0.57 m with the margin).
"""

# A sum of intervals this close below a period reaches it.
STAMP_ROUNDING_S = 1e-6
