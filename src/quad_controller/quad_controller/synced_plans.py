"""The controller's side of replans in lockstep, without ROS (docs/interfaces.md, 'Replans
in lockstep'): the plans held for the time they take effect, which odometry may be
answered, the odometry held meanwhile, and the give-up after the replan-sync timeout.

The controller answers no odometry stamped at or after a check's effective time before
the planner's answer, switches to a plan exactly at the first odometry stamped at or after
the plan's stamp, and (moving obstacles, the reactive layer on) answers odometry t only
with the world stamped t.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from apf_common.contracts.replan_sync import SyncFollower

MAX_PENDING_PLANS = 16  # plans held for their time (anyone can publish plan)

# A plan to fly now: (waypoints (N, 3), the sim time it is flown from (s), its stamp (ns)).
Switch = tuple[np.ndarray, float, int]


class SyncedPlans:
    """What the controller holds for the planner's answers (:class:`SyncFollower`)."""

    def __init__(self, follower: SyncFollower | None = None, scans: Any = None) -> None:
        self.follower = follower or SyncFollower()
        self.scans = scans  # on the scans: their ``ready(stamp_ns)`` (None: not on them)
        self.pending: dict[int, np.ndarray] = {}  # plans by stamp (ns), for their time
        self.applied: list[int] = []  # stamps of the plans taken lately
        self.held: Any = None  # the odometry awaiting an answer
        self.held_since: float | None = None  # wall s
        self.world_stamp_ns: int | None = None  # the newest world/obstacles' stamp
        self.world_moving = False
        self.given_up = False  # the timeout passed: plans and worlds as they come

    def hold_plan(self, stamp_ns: int, points: np.ndarray, last_control_ns: int | None) -> bool:
        """Keep a plan stamped after the odometry answered last for its time (True), while
        the planner is followed; False: fly it now."""
        if self.follower.hold_ns is None or last_control_ns is None or stamp_ns <= last_control_ns:
            return False
        self.pending[stamp_ns] = points
        while len(self.pending) > MAX_PENDING_PLANS:
            del self.pending[min(self.pending)]
        return True

    def taken(self, stamp_ns: int) -> None:
        """A plan stamped ``stamp_ns`` was handed to the core (flown or refused)."""
        self.applied = [*self.applied[-(MAX_PENDING_PLANS - 1) :], stamp_ns]

    def world(self, stamp_ns: int, moving: bool) -> None:
        """A world/obstacles message stamped ``stamp_ns`` came (``moving``: it has a
        moving obstacle)."""
        self.world_stamp_ns = max(self.world_stamp_ns or 0, stamp_ns)
        self.world_moving = self.world_moving or moving

    def world_ready(self, stamp_ns: int, reactive: bool) -> bool:
        """The world stamped for odometry ``stamp_ns`` is here (or it does not move, the
        reactive layer is off, or the wait was given up), and on the scans every scan
        stamped up to it."""
        if self.given_up:
            return True
        if self.scans is not None and not self.scans.ready(stamp_ns):
            return False  # the scans of its time, as the world of its time
        if not (self.world_moving and reactive):
            return True
        return self.world_stamp_ns is not None and self.world_stamp_ns >= stamp_ns

    def ready(self, stamp_ns: int) -> tuple[bool, list[Switch]]:
        """(odometry stamped ``stamp_ns`` may be answered, the plans to switch to first,
        in order, each from its own stamp)."""
        sync = self.follower
        if sync.blocked(stamp_ns):
            return False, []
        for answer in sync.peek_due(stamp_ns):
            e = answer.effective_ns
            if answer.replanned and e not in self.pending and e not in self.applied:
                return False, []  # its plan has not come yet
        switches: list[Switch] = []
        for answer in sync.due(stamp_ns):
            points = self.pending.pop(answer.effective_ns, None)
            if points is not None:
                switches.append((points, answer.effective_ns * 1e-9, answer.effective_ns))
        for stamp in [s for s in self.pending if s <= stamp_ns]:
            # Announced by no answer (another publisher): from its time, as any plan.
            switches.append((self.pending.pop(stamp), stamp * 1e-9, stamp))
        return True, switches

    def hold(self, odometry: Any, wall: float) -> None:
        """Keep ``odometry`` until it may be answered (the wait timed from the first)."""
        if self.held_since is None:
            self.held_since = wall
        self.held = odometry

    def answered(self) -> None:
        """Odometry was answered: no wait is running."""
        self.held_since = None

    def release(self) -> Any:
        """The odometry held (None: none), to be tried again."""
        held, self.held = self.held, None
        return held

    def timed_out(self, wall: float, timeout: float) -> bool:
        """The held odometry has waited longer than ``timeout`` (0: never)."""
        if self.held is None or self.held_since is None or timeout <= 0.0:
            return False
        return wall - self.held_since > timeout

    def give_up(self, t: float) -> list[Switch]:
        """Follow the planner no more: every held plan, by stamp, flown from ``t``."""
        self.follower.stop_following()
        self.given_up = True
        return [(self.pending.pop(stamp), t, stamp) for stamp in sorted(self.pending)]
