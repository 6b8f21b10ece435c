"""QoS profiles chosen on purpose, one per kind of traffic.

- ``LATCHED``: things a late joiner must still get (the plan, the world, events,
  status): reliable, transient local, keep last 1 (events keep more, see ``EVENTS``).
- ``CONTROL``: the lockstep loop (odometry, rotor commands, clock). Reliable, because a
  lost message in lockstep stalls a step until its timeout; volatile and shallow,
  because only the newest state matters.
  Telemetry that analysis needs complete (actual rotor speeds, the reference) uses it
  too.
- ``TF`` and ``TF_STATIC``: those of tf2_ros's ``TransformBroadcaster`` and
  ``StaticTransformBroadcaster``, so every tf2 listener matches them.
"""

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

LATCHED = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=1,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
)

EVENTS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=100,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
)

CONTROL = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=10,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)

# tf2_ros.DynamicBroadcasterQoS and StaticBroadcasterQoS.
TF = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=100,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)

TF_STATIC = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=1,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
)
