"""A second source of time or odometry on the graph, as the mission's watchers see it.

Anyone on the graph may publish ``/clock`` or a vehicle's ``quad/odom``: a second
publisher makes sim time jump (backwards too) or feeds the judge another vehicle's
position. The mission monitor node and ``apf_mission``'s in-process monitor look at the
publishers of both (:func:`extra_publishers`) and at odometry stamps that go back in time
(:class:`BackwardsStamps`), and say so under the verdict (docs/security.md).
"""

from __future__ import annotations

import math

from rclpy.node import Node


def extra_publishers(node: Node, topic: str) -> str | None:
    """One line when ``topic`` (resolved in ``node``'s namespace) has more than one
    publisher, naming their nodes; None when it has one or none."""
    resolved = node.resolve_topic_name(topic)
    infos = node.get_publishers_info_by_topic(resolved)
    if len(infos) <= 1:
        return None
    names = sorted(
        f'{info.node_namespace.rstrip("/")}/{info.node_name}'.replace('//', '/') for info in infos
    )
    return (
        f'{resolved} has {len(infos)} publishers ({", ".join(names)}): a second source of '
        f'{"sim time" if resolved == "/clock" else "odometry"} on the graph'
    )


class BackwardsStamps:
    """Counts the stamps of one topic that go back in time: one writer's messages arrive in
    order, so a stamp earlier than the last one seen means a second writer."""

    def __init__(self, topic: str) -> None:
        self.topic = topic
        self.last = -math.inf
        self.count = 0
        self.first: tuple[float, float] | None = None  # (the stamp, the one before), s

    def update(self, stamp: float) -> bool:
        """Take one stamp (s); True when it goes back in time."""
        if stamp < self.last:
            self.count += 1
            if self.first is None:
                self.first = (stamp, self.last)
            self.last = stamp
            return True
        self.last = stamp
        return False

    def note(self) -> str | None:
        """One line when stamps went back, None when they never did."""
        if self.first is None:
            return None
        stamp, before = self.first
        return (
            f'{self.topic} went back in time {self.count} times (first to t = {stamp:.3f} s '
            f'after t = {before:.3f} s): a second source of odometry on the graph'
        )
