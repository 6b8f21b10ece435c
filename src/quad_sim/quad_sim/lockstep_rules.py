"""The simulator's rules of time, without ROS: when the next odometry period may be
integrated (docs/interfaces.md, 'Lockstep' and 'Replans in lockstep').

- :func:`command_timing`: whether a rotor command answers the period now, an earlier
  one (late) or one not reached (ahead).
- :class:`LockstepTurn`: the period waits for every vehicle's command (the flight starts
  once each has sent one), or for the lockstep timeout.
- :class:`ReplanWait`: the period waits for the planners' answers of the replan checks it
  needs, or gives a planner up after the replan-sync timeout.
- :class:`Pacer`: at a real-time factor, when sim time may run on.
- :class:`MissionVerdicts`: the mission's verdicts, per vehicle, that hold sim time.

The node (``quad_sim.sim_node``) feeds them its messages and wall times and acts on their
answers (integrates, logs, publishes).
"""

from __future__ import annotations

from collections.abc import Sequence

from apf_common.contracts.mission_status import COLLIDED, REACHED
from apf_common.contracts.replan_sync import SyncFollower

NOW, LATE, AHEAD = 'now', 'late', 'ahead'
MAX_CATCH_UP = 10  # odometry periods one paced callback may integrate to catch up


def command_timing(stamp_ns: int, now_ns: int, awaited_ns: int | None = None) -> str:
    """``NOW`` for a command stamped for the period now; ``LATE`` for an answer to an
    earlier period (applying it would make the flight depend on the timing); ``AHEAD``
    for one stamped for a period not reached (it would step the simulation for whoever
    sent it: docs/security.md). ``awaited_ns``: the stamp of the odometry the vehicle
    was last handed, which its command answers (measured before the period when the
    odometry is late; default: the period's own); a command stamped between it and the
    period answers no odometry (a failsafe timer's): ``LATE`` too, so that what is flown
    does not depend on when it arrives."""
    if stamp_ns > now_ns:
        return AHEAD
    return NOW if stamp_ns == (now_ns if awaited_ns is None else awaited_ns) else LATE


class LockstepTurn:
    """Whose command the period awaits. The flight starts once every vehicle has sent a
    command; then each period is integrated once every vehicle's command for it has come,
    or, after ``timeout`` wall seconds, with the last commands held (counted). A vehicle
    handed no odometry in a period (its sensor's rate, a drop, the first periods of a
    delay: :meth:`expect`) owes no command for it and holds its last; before the flight
    starts, a period that awaits a command waits for it without a timeout."""

    def __init__(self, names: Sequence[str], timeout: float) -> None:
        self.names = list(names)
        self.timeout = timeout
        self.answered = [False] * len(self.names)  # the command for the period now came
        self.commanded = [False] * len(self.names)  # a first command came
        self.started = False
        self.timeouts = 0

    def command(self, index: int) -> bool:
        """Vehicle ``index``'s command for the period now came; True once started."""
        self.answered[index] = True
        if not self.started:
            self.commanded[index] = True
            self.started = all(self.commanded)
        return self.started

    @property
    def missing(self) -> list[str]:
        """The vehicles whose command for the period has not come."""
        return [n for n, done in zip(self.names, self.answered, strict=True) if not done]

    def expect(self, handed: Sequence[bool]) -> None:
        """The period now: whether each vehicle was handed odometry (owes a command)."""
        self.answered = [not h for h in handed]

    @property
    def all_answered(self) -> bool:
        return all(self.answered)

    def due(self, waited: float) -> bool:
        """Whether the period may be integrated after ``waited`` wall s since the last;
        a timeout is counted (:attr:`timeouts`: the first is the one to log)."""
        if all(self.answered):
            return True
        if not self.started or waited < self.timeout:
            return False
        self.timeouts += 1
        return True

    def advanced(self) -> None:
        """The period was integrated: the next one awaits every command again."""
        self.answered = [False] * len(self.names)


class ReplanWait:
    """Whether the next period needs an answer of a planner that has not come (replan
    sync); after ``timeout`` wall s (0: never) the waited-for planners are given up."""

    def __init__(self, timeout: float) -> None:
        self.timeout = timeout
        self.since: float | None = None  # wall s the wait began

    def blocks(
        self,
        followers: Sequence[SyncFollower | None],
        next_ns: int,
        period_ns: int,
        now: float,
    ) -> tuple[bool, list[int]]:
        """(the period waits, the indices of the followers given up now: each to stop
        following its planner)."""
        blocking = [
            i
            for i, follower in enumerate(followers)
            if follower is not None and follower.blocked(next_ns, period_ns)
        ]
        if not blocking:
            self.since = None
            return False, []
        if self.since is None:
            self.since = now
        if self.timeout > 0.0 and now - self.since > self.timeout:
            self.since = None
            return False, blocking
        return True, []


class Pacer:
    """Sim time at ``rtf`` times wall time, from the last :meth:`restart`; far behind (a
    slow machine) it restarts rather than race to catch up."""

    def __init__(self, rtf: float, period_ns: int) -> None:
        self.rtf = rtf
        self.period_ns = period_ns
        self.wall = 0.0
        self.sim_ns = 0

    def restart(self, wall: float, sim_ns: int) -> None:
        self.wall, self.sim_ns = wall, sim_ns

    def due(self, wall: float, now_ns: int) -> bool:
        """True when the period after ``now_ns`` may be integrated at wall time ``wall``."""
        allowed = self.sim_ns + (wall - self.wall) * self.rtf * 1e9
        if now_ns + self.period_ns <= allowed + 1e3:
            if allowed - now_ns > MAX_CATCH_UP * self.period_ns:
                self.restart(wall, now_ns)
            return True
        return False


def fleet_phase(phases: Sequence[str]) -> str:
    """The fleet's verdict from its vehicles' terminal phases: reached when all reached,
    else collided when any collided, else the first other failure (timed out)."""
    if all(phase == REACHED for phase in phases):
        return REACHED
    if COLLIDED in phases:
        return COLLIDED
    return next(phase for phase in phases if phase != REACHED)


class MissionVerdicts:
    """The mission's terminal phases per vehicle. A single vehicle's verdict holds sim
    time at once; a fleet's holds it once every vehicle has its own (the others fly on
    meanwhile), with the fleet's verdict (:func:`fleet_phase`)."""

    def __init__(self, vehicles: int) -> None:
        self.phases: list[str | None] = [None] * vehicles
        self.held: str | None = None  # why sim time holds, None while flying

    def verdict(self, index: int, phase: str) -> bool:
        """Vehicle ``index``'s verdict ``phase``; True when it is taken (the first for that
        vehicle, before sim time holds)."""
        if self.held is not None or self.phases[index] is not None:
            return False
        self.phases[index] = phase
        if None not in self.phases:
            self.held = phase if len(self.phases) == 1 else fleet_phase(self.phases)
        return True
