"""QoS by role (STYLE.md 7): reliable lockstep traffic, latched descriptions."""

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

# Lockstep traffic must not be lost: reliable, and deep enough for a burst.
LOCKSTEP_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                          reliability=ReliabilityPolicy.RELIABLE,
                          durability=DurabilityPolicy.VOLATILE)
# Their publishers keep a second of history at 1 kHz: with KEEP_LAST a reliable writer drops
# the samples its history cannot hold, so a reader that stalls (the recorder: 196 joint
# states lost in one 0.2 s stall, a graph test on a fresh clone) would lose them; the reader
# catches up instead. Depth is not matched between writer and reader (readers keep 10).
LOCKSTEP_PUB_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000,
                              reliability=ReliabilityPolicy.RELIABLE,
                              durability=DurabilityPolicy.VOLATILE)
# A reader outside the loop that must get every sample (a test's recorder, a plot) keeps
# the publishers' second of backlog. With the loop's depth of 10 a reader that stalls for
# 10 ms loses samples: a reliable reader acknowledges what its history holds, and KEEP_LAST
# overwrites what it has not taken yet.
COMPLETE_READER_QOS = LOCKSTEP_PUB_QOS
# Latched state and descriptions (/scene/task, /assembly/state, /nac/mode): the last one
# reaches late subscribers.
LATCHED_QOS = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)
