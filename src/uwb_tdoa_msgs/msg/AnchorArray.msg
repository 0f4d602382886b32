# An anchor constellation; header.frame_id names the frame of every position.
std_msgs/Header header
Anchor[] anchors
