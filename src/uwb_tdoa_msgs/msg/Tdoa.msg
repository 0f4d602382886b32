# One time-difference-of-arrival measurement between two UWB anchors.
std_msgs/Header header   # stamp = reception time of the later packet
uint8 anchor_a           # reference anchor (its range is subtracted)
uint8 anchor_b
float64 distance_diff    # metres: |p - a_b| - |p - a_a|
float64 variance         # m^2; 0 = let the consumer use its configured noise
