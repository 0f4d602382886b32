# A UWB anchor: its id on air and its antenna position in the header's frame (metres).
uint8 id
geometry_msgs/Point position
