"""QoS profiles the stack shares."""

from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

# Published once and kept for late joiners (RViz, an estimator started later).
LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
