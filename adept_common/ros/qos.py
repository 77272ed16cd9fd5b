"""QoS by role (STYLE.md 7): reliable lockstep traffic, latched descriptions."""

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

# Lockstep traffic must not be lost: reliable, and deep enough for a burst.
LOCKSTEP_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                          reliability=ReliabilityPolicy.RELIABLE,
                          durability=DurabilityPolicy.VOLATILE)
# Latched state and descriptions (/scene/task, /assembly/state, /nac/mode): the last one
# reaches late subscribers.
LATCHED_QOS = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)
