"""When a vehicle counts as arrived: close to the goal, slow, for long enough (sim time).

One rule for everyone who judges a flight: the mission runner's judge (``apf_mission``)
decides with it while flying, ``apf_analyze`` finds with it where a recorded flight ended
when the bag has no mission status. Plain Python (no numpy, no ROS), so both may import it
(docs/interfaces.md, 'Packages and what each may import').
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass, replace


@dataclass(frozen=True)
class GoalCriteria:
    """When the vehicle counts as arrived: close, slow, and for long enough (sim time)."""

    tolerance: float = 0.25  # m, distance to the goal (the caller chooses 2-D or 3-D)
    # m/s: slower than this counts as hovering (not a speed limit: the controller's
    # max_speed is the cruise's).
    hold_speed: float = 0.1
    hold_time: float = 1.0  # s of sim time
    # In gusts (:meth:`in_gusts`): the speed judged is the mean over the hold, the
    # displacement over the last hold_time s divided by it, not each sample's.
    averaged: bool = False

    def in_gusts(self, gusty: bool) -> GoalCriteria:
        """The rule for the air flown: with gusts (``gusty``) a hover is never slower than
        ``hold_speed`` from moment to moment, so the hold's mean speed is judged."""
        return replace(self, averaged=bool(gusty))

    def __post_init__(self) -> None:
        for name in ('tolerance', 'hold_speed'):
            value = getattr(self, name)
            if not math.isfinite(value) or value <= 0.0:
                raise ValueError(f'{name} must be positive, got {value}')
        if not math.isfinite(self.hold_time) or self.hold_time < 0.0:
            raise ValueError(f'hold_time must not be negative, got {self.hold_time}')


class HoverDetector:
    """True once the vehicle has hovered at the goal for ``hold_time`` of sim time.

    Each :meth:`update` gives one odometry sample. The hold starts at the first sample that
    is inside the tolerance and slower than ``hold_speed`` and restarts whenever a sample is
    not; a change of goal restarts it too. With ``criteria.averaged`` (gusts) a sample's
    speed is not judged: the hold starts inside the tolerance, restarts outside it, and
    counts once it is ``hold_time`` long and the displacement since the last sample at or
    before ``hold_time`` ago is within ``hold_speed`` times their time apart. Samples may
    be sparse (the monitor thins odometry): the hold is measured between sample stamps,
    not counted in samples. The distance is taken in as many dimensions as the goal has
    (position and goal alike).
    """

    def __init__(self, criteria: GoalCriteria | None = None) -> None:
        self.criteria = criteria or GoalCriteria()
        self.holding_since: float | None = None
        self._goal: tuple[float, ...] | None = None
        self._held: deque[tuple[float, list[float]]] = deque()  # averaged: the hold's samples

    def reset(self) -> None:
        self.holding_since = None
        self._held.clear()

    def update(
        self, t: float, position: Sequence[float], speed: float, goal: Sequence[float]
    ) -> bool:
        goal = tuple(float(v) for v in goal)
        if self._goal is None or goal != self._goal:
            self._goal = goal
            self.holding_since = None
        point = [float(v) for v in position][: len(goal)]
        distance = math.dist(point, goal)
        c = self.criteria
        slow = c.averaged or speed <= c.hold_speed
        close = distance <= c.tolerance and slow
        if not (close and math.isfinite(distance) and math.isfinite(speed)):
            self.reset()
            return False
        if self.holding_since is None or t < self.holding_since:
            self.reset()
            self.holding_since = t
        if not c.averaged:
            return t - self.holding_since >= c.hold_time
        held = self._held
        held.append((t, point))
        while len(held) > 1 and held[1][0] <= t - c.hold_time:
            held.popleft()  # keep one sample at or before hold_time ago
        then, where = held[0]
        if t - self.holding_since < c.hold_time or then > t - c.hold_time:
            return False
        return math.dist(point, where) <= c.hold_speed * (t - then)
