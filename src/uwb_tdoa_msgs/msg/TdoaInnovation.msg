# One TDOA update of the estimator, fused or rejected, for auditing its gate.
std_msgs/Header header           # stamp = the measurement's stamp
uint8 anchor_a                   # reference anchor
uint8 anchor_b
float64 innovation               # metres: measured - predicted distance_diff
float64 innovation_variance      # m^2: prior S = H P H^T + R
float64 mahalanobis_distance     # |innovation| / sqrt(innovation_variance)
bool accepted                    # false = rejected by the gate
float64 weight                   # robust weight it was fused with: 1 full, 0 rejected
