"""Deterministic replans in lockstep: the planner's answers on ``planner/sync`` (no ROS).

The protocol (docs/interfaces.md, 'Replans in lockstep'):

- The planner checks for a replan at the sim times ``k * replan_period`` (k = 1, 2, ...;
  the start-up plan is the check at 0). A check at ``t_c`` uses the first odometry
  stamped at or after ``t_c`` (stamp ``t_i``, the *input* time) and, when obstacles move,
  the ``world/obstacles`` stamped ``t_i``: both awaited, never the latest arrived.
- A plan made at that check is stamped ``t_e = t_i + planning_latency`` (the *effective*
  time) and the check is answered on ``planner/sync`` with a :class:`SyncAnswer`, whether
  it replanned or not.
- The simulator publishes no odometry stamped at or after ``t_c + planning_latency``
  (except the first one at or after ``t_c``, which the check needs) before it has that
  check's answer; the controller answers no odometry stamped at or after it either, and
  switches to a plan exactly at the first odometry stamped at or after ``t_e``.

:class:`SyncFollower` is that rule for the simulator and the controller: which stamps
may pass, and which plans take effect when. :class:`StampedBuffer` keeps messages by
stamp for a node that needs the one stamped for a time (the world at t). Stamps are
integer nanoseconds, so equal times compare equal.
"""

from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass
from typing import Any, Generic, TypeVar

from apf_common.contracts import json_message

T = TypeVar('T')

# A peer could flood planner/sync: a follower keeps at most this many answers ahead.
MAX_PENDING = 64
MAX_TEXT = 4096  # characters of one answer; a longer message is not an answer


@dataclass(frozen=True)
class SyncAnswer:
    """The planner's answer to the replan check at ``check_ns``.

    ``input_ns``: the stamp of the odometry (and world) it used; ``effective_ns``: when
    its plan takes effect (the plan's ``header.stamp``), ``input_ns + latency_ns``;
    ``replanned``: a plan stamped ``effective_ns`` was published (``plan_id``, the
    planner's count, and ``reason``); ``next_check_ns``: the next check (None: no more
    checks, the world cannot change); ``latency_ns``: the planning latency.
    """

    check_ns: int
    input_ns: int
    effective_ns: int
    replanned: bool
    next_check_ns: int | None
    latency_ns: int
    plan_id: int | None = None
    reason: str | None = None

    def to_json(self) -> str:
        """The ``planner/sync`` message's text."""
        return json_message.encode(asdict(self))

    @property
    def hold_ns(self) -> int | None:
        """The first stamp that needs the answer of the next check (None: none does)."""
        if self.next_check_ns is None:
            return None
        return self.next_check_ns + self.latency_ns


def _int(value: Any, name: str, minimum: int = 0) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < minimum:
        raise ValueError(f'{name} must be an integer >= {minimum}, not {value!r}')
    return value


def parse_answer(text: str) -> SyncAnswer:
    """A ``planner/sync`` message's answer; raises ValueError naming what is wrong
    (anyone on the graph can publish the topic: docs/security.md)."""
    if len(text) > MAX_TEXT:
        raise ValueError(f'longer than {MAX_TEXT} characters')
    try:
        data = json.loads(text)
    except ValueError:
        raise ValueError('not JSON') from None
    if not isinstance(data, dict):
        raise ValueError('not a JSON object')
    check = _int(data.get('check_ns'), 'check_ns')
    used = _int(data.get('input_ns'), 'input_ns', check)
    latency = _int(data.get('latency_ns'), 'latency_ns', 1)
    effective = _int(data.get('effective_ns'), 'effective_ns')
    if check > 0 and effective != used + latency:
        raise ValueError('effective_ns is not input_ns + latency_ns')
    replanned = data.get('replanned')
    if not isinstance(replanned, bool):
        raise ValueError(f'replanned must be true or false, not {replanned!r}')
    following = data.get('next_check_ns')
    if following is not None:
        following = _int(following, 'next_check_ns', check + 1)
    plan_id = data.get('plan_id')
    if plan_id is not None:
        plan_id = _int(plan_id, 'plan_id')
    reason = data.get('reason')
    if reason is not None and not isinstance(reason, str):
        raise ValueError('reason must be a string')
    return SyncAnswer(check, used, effective, replanned, following, latency, plan_id, reason)


class AnswerReader:
    """Reads ``planner/sync`` messages for a follower (the simulator, the controller): a
    malformed one is refused, counted and logged at most once per ``throttle_s``, as
    anyone on the graph can publish the topic (docs/security.md)."""

    def __init__(self, logger: Any, throttle_s: float, tag: str = '') -> None:
        self.logger = logger
        self.throttle_s = throttle_s
        self.tag = tag  # the vehicle's, in a fleet's simulator ('uav1: ')
        self.refused = 0

    def read(self, text: str) -> SyncAnswer | None:
        try:
            return parse_answer(text)
        except ValueError as err:
            self.refused += 1
            self.logger.warning(
                f'{self.tag}planner/sync message refused ({err}; {self.refused} so far)',
                throttle_duration_sec=self.throttle_s,
            )
            return None


@dataclass(frozen=True)
class ReplanSchedule:
    """The planner's check times: ``k * period_ns``; plans take effect ``latency_ns``
    after the stamp of the inputs they were made from."""

    period_ns: int
    latency_ns: int

    @classmethod
    def from_seconds(cls, period: float, latency: float) -> ReplanSchedule:
        if not (math.isfinite(period) and math.isfinite(latency)):
            raise ValueError('replan_period and planning_latency must be finite')
        schedule = cls(round(period * 1e9), round(latency * 1e9))
        if schedule.period_ns <= 0 or schedule.latency_ns <= 0:
            raise ValueError('replan_period and planning_latency must be positive')
        return schedule

    def next_check(self, after_ns: int) -> int:
        """The first check time strictly after ``after_ns``."""
        return (after_ns // self.period_ns + 1) * self.period_ns

    def effective(self, input_ns: int) -> int:
        return input_ns + self.latency_ns


class StampedBuffer(Generic[T]):
    """Messages by stamp (ns), for a consumer that needs the one stamped ``t`` (awaited,
    never the latest arrived): :meth:`put` keeps those stamped at or after the time still
    needed (:meth:`drop_before` moves it on), at most ``limit`` of them."""

    def __init__(self, limit: int = 10_000) -> None:
        self.limit = limit
        self.since_ns = 0
        self.items: dict[int, T] = {}

    def put(self, stamp_ns: int, item: T) -> bool:
        """Keep ``item``; False when it is older than needed or the buffer is full."""
        if stamp_ns < self.since_ns or len(self.items) >= self.limit:
            return False
        self.items[stamp_ns] = item
        return True

    def get(self, stamp_ns: int) -> T | None:
        return self.items.get(stamp_ns)

    def first_after(self, stamp_ns: int) -> T | None:
        """The earliest item stamped after ``stamp_ns`` (None: none yet)."""
        later = [s for s in self.items if s > stamp_ns]
        return self.items[min(later)] if later else None

    def drop_before(self, stamp_ns: int) -> None:
        """Nothing stamped before ``stamp_ns`` is needed any more."""
        self.since_ns = max(self.since_ns, stamp_ns)
        self.items = {s: m for s, m in self.items.items() if s >= self.since_ns}

    def __len__(self) -> int:
        return len(self.items)


class PeriodicStream(Generic[T]):
    """The messages of one writer that publishes one every ``period_ns`` of sim time,
    each stamped with the first simulator period at or after its time (the simulator's
    scans), for a consumer that needs at time ``t`` exactly those stamped up to ``t``:
    whatever arrived first. One writer's messages arrive in order, so those stamped up to
    ``t`` are all here once one stamped at or after ``t``'s own period start
    (``t // period * period``) is (:meth:`complete`). At most ``limit`` wait to be taken."""

    def __init__(self, period_ns: int, limit: int = 1000) -> None:
        if period_ns <= 0:
            raise ValueError('the period must be positive')
        self.period_ns = period_ns
        self.limit = limit
        self.latest_ns = -1  # the latest stamp put
        self.taken_ns = -1  # the latest stamp taken
        self.items: dict[int, T] = {}

    def put(self, stamp_ns: int, item: T) -> bool:
        """Keep ``item``; False for a repeat, one stamped at or before one taken, or one
        too many."""
        if stamp_ns <= self.taken_ns or stamp_ns in self.items or len(self.items) >= self.limit:
            return False
        self.items[stamp_ns] = item
        self.latest_ns = max(self.latest_ns, stamp_ns)
        return True

    def complete(self, t_ns: int) -> bool:
        """Every message stamped up to ``t_ns`` has come."""
        return self.latest_ns >= t_ns // self.period_ns * self.period_ns

    def take(self, t_ns: int) -> list[T]:
        """The messages stamped up to ``t_ns`` not taken yet, in stamp order (removed)."""
        stamps = sorted(s for s in self.items if s <= t_ns)
        if stamps:
            self.taken_ns = stamps[-1]
        return [self.items.pop(s) for s in stamps]

    def __len__(self) -> int:
        return len(self.items)


def first_grid_stamp(t_ns: int, period_ns: int) -> int:
    """The first multiple of ``period_ns`` at or after ``t_ns``."""
    return -(-t_ns // period_ns) * period_ns


class SyncFollower:
    """What a follower of ``planner/sync`` (the simulator, the controller) may do.

    Before the start-up answer (the check at 0) nothing stamped at or after 0 passes;
    then data stamped ``t`` passes while ``t`` is before the next check's hold time
    (``next_check_ns + latency_ns``), or once that check's answer is here. Answers are
    taken in check order; a repeat (a latched one delivered again) or an older one is
    ignored. :meth:`due` gives the answers whose plans take effect at ``t``.
    """

    def __init__(self) -> None:
        self.expected_ns: int | None = 0  # the check whose answer is needed next
        self.hold_ns: int | None = 0  # the first stamp that needs it
        self.answers: list[SyncAnswer] = []  # taken, whose effective time has not passed
        self.taken = 0
        self.ignored = 0

    @property
    def started(self) -> bool:
        return self.taken > 0

    def on_answer(self, answer: SyncAnswer) -> bool:
        """Take an answer; False (and counted) when it is not the one awaited."""
        if self.expected_ns is None or answer.check_ns < self.expected_ns:
            self.ignored += 1
            return False
        if len(self.answers) >= MAX_PENDING:
            self.ignored += 1
            return False
        self.taken += 1
        self.answers.append(answer)
        self.expected_ns = answer.next_check_ns
        self.hold_ns = answer.hold_ns
        return True

    def blocked(self, t_ns: int, grid_ns: int | None = None) -> bool:
        """True while data stamped ``t_ns`` must wait for an answer. ``grid_ns``: the
        period of the stamps (the simulator's), so the first stamp at or after the
        awaited check always passes: the check needs it."""
        if self.hold_ns is None or t_ns < self.hold_ns:
            return False
        first_after_check = (
            grid_ns is not None
            and self.expected_ns is not None
            and self.started
            and t_ns == first_grid_stamp(self.expected_ns, grid_ns)
        )
        return not first_after_check

    def peek_due(self, t_ns: int) -> list[SyncAnswer]:
        """The answers taking effect at or before ``t_ns``, in check order (kept)."""
        return [a for a in self.answers if a.effective_ns <= t_ns]

    def due(self, t_ns: int) -> list[SyncAnswer]:
        """The answers taking effect at or before ``t_ns`` (removed; in check order)."""
        out = self.peek_due(t_ns)
        if out:
            self.answers = [a for a in self.answers if a.effective_ns > t_ns]
        return out

    def stop_following(self) -> None:
        """Given up (the planner did not answer in time): nothing waits any more."""
        self.expected_ns = self.hold_ns = None
        self.answers = []
