"""QoS by role (STYLE.md 7): reliable lockstep writers, best-effort loop readers, latched state."""

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

# Lockstep traffic that must not be lost (a client's commands, the tests' readers): reliable,
# and deep enough for a burst.
LOCKSTEP_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                          reliability=ReliabilityPolicy.RELIABLE,
                          durability=DurabilityPolicy.VOLATILE)
# The loop's own readers of those topics (adept_sim, ft_sensor, nac_controller,
# assembly_supervisor) take them best effort from the reliable writers. The middleware's
# floor under the chain, a bare three-process ring of the lockstep pattern
# (bench/dds_ring.py): 2808-3142 steps/s with reliable readers, 3380-3965 best effort; the
# graph in free space (bench/lockstep.py, six alternated pairs): medians 776 and 882. In the
# loop one message per topic and step is in flight, which shared memory delivers (a reliable
# reader's history of 10 would drop old samples too); across hosts (UDP) a lost datagram is
# a lockstep miss: set qos_overrides.<topic>.subscription.reliability to reliable
# (lockstep_subscription).
LOOP_READER_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                             reliability=ReliabilityPolicy.BEST_EFFORT,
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
