"""The controller's core loop without ROS: plan -> trajectory -> nested PD, with a failsafe.

:class:`FlightController` is what the node drives: ``set_plan`` on each new plan,
``on_odometry`` on each odometry message, ``on_timer`` on a sim-time timer. It owns the
trajectory (replanned from the current reference on a new plan), the nested PD loops and
the odometry failsafe.

Failsafe: odometry that is not finite, or older than ``odom_timeout`` (by its stamp, or
because none came for that long), never reaches the loops. The command is then every
rotor at the hover speed (eq. 8): exactly m g of thrust and no moment, open loop, since
there is no trustworthy state to close a loop on. The reference is held at the last good
position. When good odometry returns, a trajectory from that hold position (at rest)
through the rest of the plan takes over, so the reference does not jump.

Plans: every plan passes :mod:`quad_controller.plan_check` (limits, and the known world
when one is given, including the straight link from the vehicle's motion onto the plan)
and must give a trajectory within the design's sample caps. A refused plan changes
nothing: the vehicle flies on along the previous plan, or holds its position when there
is none; :attr:`FlightController.plans_refused` counts them (per kind in
:attr:`FlightController.refusals`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from apf_common.contracts.evasion import EvasionEnd, EvasionStart, end_record, start_record
from apf_world.flight_settings import STAMP_RESOLUTION
from quad_controller.control import ControlOutput, NestedPDController
from quad_controller.late_odometry import LateOdometry
from quad_controller.plan_check import (
    UNFLYABLE,
    KnownWorld,
    PlanLimits,
    PlanRefusedError,
    checked_waypoints,
)
from quad_controller.reactive import Evasion, EvasionSettings, ObstacleTrack, evade
from quad_controller.trajectory import (
    CornerRoom,
    ReferencePoint,
    Trajectory,
    TrajectoryError,
    TrajectoryLimits,
    design_from_state,
    design_trajectory,
    lead_distance,
    tail_from_nearest,
)
from quad_model.rotation import euler_zxy
from quad_model.vehicle import VehicleParams

TRACKING = 'tracking'  # flying the trajectory (or holding where it ends)
HOLDING = 'holding'  # no plan yet: holding the first good position
FAILSAFE = 'failsafe'  # odometry unusable: open-loop hover


@dataclass(frozen=True)
class StepResult:
    """What to publish: rotor speeds (rad/s), the reference now, the mode, an event
    (``'failsafe: <reason>'`` when the failsafe engages, ``'resumed'`` when it clears),
    and the plan dropped at this step when its trajectory could not be made."""

    rotor_speeds: np.ndarray
    reference: ReferencePoint
    mode: str
    output: ControlOutput
    event: str | None = None
    refused: PlanRefusedError | None = None
    # The reactive layer: its weight at this step (0: the planned reference) and, when an
    # evasive action starts or ends at this step, its record (docs/interfaces.md,
    # 'quad/evasion').
    evasion_weight: float = 0.0
    evasion_event: EvasionStart | EvasionEnd | None = None
    # A warning line: the loops handed over at this step (quad_controller.late_odometry).
    notice: str | None = None


def state_is_finite(
    position: np.ndarray, velocity: np.ndarray, rotation: np.ndarray, body_rates: np.ndarray
) -> bool:
    return all(np.all(np.isfinite(v)) for v in (position, velocity, rotation, body_rates))


class FlightController:
    """Plan in, odometry in, rotor speeds out (no ROS)."""

    def __init__(
        self,
        params: VehicleParams,
        limits: TrajectoryLimits | None = None,
        controller: NestedPDController | None = None,
        odom_timeout: float = 0.1,
        plan_limits: PlanLimits | None = None,
        world: KnownWorld | None = None,
        evasion: EvasionSettings | None = None,
        handback_delay: float = 0.5,
        late: LateOdometry | None = None,
    ) -> None:
        self.params = params.validated()
        self.limits = (limits or TrajectoryLimits()).validated()
        self.controller = controller or NestedPDController(self.params)
        self.odom_timeout = float(odom_timeout)
        self.plan_limits = plan_limits or PlanLimits()
        self.world = world
        self.plans_refused = 0
        self.refusals: dict[str, int] = {}  # refusal kind -> count
        self.plan: np.ndarray | None = None
        self.trajectory: Trajectory | None = None
        self.yaw: float | None = None
        self.hold_position: np.ndarray | None = None
        self.last_good_stamp: float | None = None
        self.last_position: np.ndarray | None = None
        self.failsafe_reason: str | None = None
        self.replans = 0
        # The reactive layer (None: off) and the obstacles it sees.
        if evasion is not None:
            # The layer shapes the command of eq. 11: it needs its gains in x and y.
            gains = self.controller.position_gains
            evasion = replace(evasion, position_gains=(float(gains.kp[0]), float(gains.kd[0])))
        self.evasion = None if evasion is None else evasion.validated()
        self.handback_delay = float(handback_delay)
        field_size = None if evasion is None else evasion.field_size
        origin = (0.0, 0.0) if evasion is None else evasion.field_origin
        self.obstacles = ObstacleTrack(field_size, origin)
        self.last_velocity: np.ndarray | None = None
        self.evading = False
        self.evasions = 0  # evasive actions started
        self._episode: dict | None = None
        self._clear_since: float | None = None
        # The gust set's guard: its hand-over on odometry later than the set holds with.
        self.late = late

    @property
    def in_failsafe(self) -> bool:
        return self.failsafe_reason is not None

    # -- plan ---------------------------------------------------------------------------
    def set_plan(self, waypoints: np.ndarray, now: float) -> Trajectory | None:
        """Take a new plan (N, 3). In flight the trajectory is replanned from the current
        reference (no jump); before the first good odometry it waits for it.

        Raises :class:`PlanRefusedError` (counted) and keeps the plan and trajectory it had.
        """
        try:
            points = checked_waypoints(waypoints, self.plan_limits)
            if self.world is not None:
                self.world.check(points)
            if self.last_position is None or self.in_failsafe:
                trajectory = None  # designed when good odometry comes (on_odometry)
            elif self.evading:
                # Evading: the vehicle is off the planned reference; the new plan starts
                # from where it is and how it moves.
                trajectory = self._design_from_state(points, now)
            elif self.trajectory is None:
                trajectory = self._design(points, self.hold_position, now)
            else:
                trajectory = self._replan(points, now)
        except PlanRefusedError as err:
            self.count_refusal(err)
            raise
        self.plan = points
        if trajectory is not None:
            if self.trajectory is not None:
                self.replans += 1
            self.trajectory = trajectory
        return trajectory

    def count_refusal(self, err: PlanRefusedError) -> None:
        self.plans_refused += 1
        self.refusals[err.kind] = self.refusals.get(err.kind, 0) + 1

    def _design(self, points: np.ndarray, start: np.ndarray, now: float) -> Trajectory:
        """A trajectory from rest at ``start`` through ``points``, or :class:`PlanRefusedError`
        (the link onto the plan crosses something, or the design exceeds its caps)."""
        if self.world is not None:
            self.world.check_link(start, points[0])
        try:
            return design_trajectory(
                points, self.limits, start_position=start, start_time=now, yaw=self.yaw,
                corner_room=self.corner_room,
            )  # fmt: skip
        except TrajectoryError as err:
            raise PlanRefusedError(UNFLYABLE, str(err)) from None

    def _design_from_state(self, points: np.ndarray, now: float) -> Trajectory:
        """A trajectory from where the vehicle is and how it moves onto the plan (the
        hand-back after an evasion, and plans during one); from rest where the vehicle is
        when carrying on at its velocity for the filters' lead would pass within the
        vehicle radius of a static obstacle or wall."""
        here = self.last_position
        velocity = self.last_velocity if self.last_velocity is not None else np.zeros(3)
        try:
            if self.world is not None:
                ahead = here + lead_distance(self.limits, velocity)
                self.world.check_link(here, ahead)
                self.world.check_link(ahead, tail_from_nearest(points, ahead)[0])
            return design_from_state(
                points, self.limits, here, velocity, now, self.yaw or 0.0, self.corner_room
            )
        except (PlanRefusedError, TrajectoryError):
            return self._design(tail_from_nearest(points, here), here, now)

    @property
    def corner_room(self) -> CornerRoom | None:
        """The known world's room to cut the trajectory's corners (None: no world known,
        corners are cut by ``corner_tolerance`` only)."""
        return None if self.world is None else self.world.corner_room

    def set_obstacles(self, stamp: float, obstacles: tuple) -> None:
        """The obstacles as a ``world/obstacles`` message stamped ``stamp`` (sim s) has them
        (shapes and velocities); the reactive layer propagates them to each step's time."""
        self.obstacles.update(stamp, obstacles)

    def _replan(self, points: np.ndarray, now: float) -> Trajectory:
        if self.world is not None:
            # The raw motion leaves for the plan's nearest point from where it is now.
            here = self.trajectory.raw_position(now)
            self.world.check_link(here, tail_from_nearest(points, here)[0])
        try:
            return self.trajectory.replanned(points, now)
        except TrajectoryError as err:
            raise PlanRefusedError(UNFLYABLE, str(err)) from None

    def _design_or_drop(
        self, points: np.ndarray, start: np.ndarray, now: float
    ) -> PlanRefusedError | None:
        """Design the trajectory of the current plan from ``start``; when that is refused,
        drop the plan (the vehicle holds) and return why."""
        try:
            self.trajectory = self._design(points, start, now)
        except PlanRefusedError as err:
            self.count_refusal(err)
            self.plan = None
            self.trajectory = None
            return err
        return None

    def set_limits(self, limits: TrajectoryLimits, now: float) -> Trajectory | None:
        """New trajectory limits (set at run time): a trajectory in flight is replanned
        with them from ``now`` (position and velocity continuous); the next design uses
        them in any case."""
        self.limits = limits.validated()
        if self.trajectory is not None and self.plan is not None and not self.in_failsafe:
            self.trajectory = self.trajectory.replanned(self.plan, now, self.limits)
        return self.trajectory

    def reference(self, now: float) -> ReferencePoint:
        """The reference at ``now``: the trajectory, or the hold position."""
        if self.trajectory is not None and not self.in_failsafe:
            return self.trajectory.sample(now)
        hold = self.hold_position if self.hold_position is not None else np.zeros(3)
        return ReferencePoint.hold(now, hold, self.yaw or 0.0)

    # -- odometry -----------------------------------------------------------------------
    def on_odometry(
        self,
        now: float,
        stamp: float,
        position: np.ndarray,
        velocity: np.ndarray,
        rotation: np.ndarray,
        body_rates: np.ndarray,
    ) -> StepResult:
        """One control step on an odometry message (world position/velocity, body-to-world
        rotation, body rates) stamped ``stamp``, received at ``now`` (both sim s).

        The loops run on the odometry's time (``stamp``), so a lockstep run is
        deterministic; ``now - stamp`` is the odometry's age.
        """
        if not state_is_finite(position, velocity, rotation, body_rates) or not math.isfinite(
            stamp
        ):
            return self._failsafe(now, 'non-finite odometry')
        if self._too_old(now - stamp):
            return self._failsafe(now, f'stale odometry ({now - stamp:.3f} s old)')
        event = refused = None
        position = np.asarray(position, dtype=float)
        if self.in_failsafe:
            event = 'resumed'
            self.failsafe_reason = None
            self.trajectory = None
            if self.plan is not None:
                # From the hold position at rest through what is left of the plan.
                tail = tail_from_nearest(self.plan, self.hold_position)
                refused = self._design_or_drop(tail, self.hold_position, stamp)
        if self.last_position is None:
            self.yaw = euler_zxy(rotation)[2]
            self.hold_position = position.copy()
        self.last_good_stamp = stamp
        self.last_position = position.copy()
        self.last_velocity = np.asarray(velocity, dtype=float).copy()
        if self.trajectory is None and self.plan is not None:
            refused = self._design_or_drop(self.plan, position, stamp)
        notice = None
        if self.late is not None and self.late.due(now, stamp):
            notice = self._hand_over()
        ref = self.reference(stamp)
        weight, record = 0.0, None
        if self.evasion is not None and self.evasion.enabled:
            # The horizontal acceleration the thrust gives now (eq. 2 at hover thrust).
            tilt = np.asarray(rotation, dtype=float)[:, 2]
            accel = self.params.gravity * tilt[:2] / max(tilt[2], 0.5)
            if self.controller.disturbance.active:  # and the wind's push it has estimated
                accel = accel + self.controller.disturbance.estimate[:2]
            ref, weight, record = self._react(ref, stamp, position, self.last_velocity, accel)
        out = self.controller.compute(ref, position, velocity, rotation, body_rates, stamp, now)
        mode = TRACKING if self.trajectory is not None else HOLDING
        return StepResult(out.rotor_speeds, ref, mode, out, event, refused, weight, record, notice)

    def _hand_over(self) -> str:
        """The loops to the late-odometry fallback, the disturbance rejection's state
        carried on; the warning line."""
        fallback = self.late.fallback
        fallback.disturbance.take_over(self.controller.disturbance)
        if fallback.predictor is not None and self.controller.predictor is not None:
            fallback.predictor.take_over(self.controller.predictor)
        self.controller = fallback
        if self.evasion is not None:  # the layer shapes eq. 11's command with its gains
            kp, kd = fallback.position_gains.kp[0], fallback.position_gains.kd[0]
            self.evasion = replace(self.evasion, position_gains=(float(kp), float(kd)))
        return self.late.notice()

    # -- the reactive layer -------------------------------------------------------------
    def _react(
        self,
        planned: ReferencePoint,
        stamp: float,
        position: np.ndarray,
        velocity: np.ndarray,
        acceleration: np.ndarray,
    ) -> tuple[ReferencePoint, float, EvasionStart | EvasionEnd | None]:
        """Apply the reactive layer at ``stamp``; start, follow and end evasive actions.

        An evasive action starts at the first step the layer acts (w > 0) and ends once it
        has not acted for ``handback_delay``: the trajectory is then designed afresh from
        the vehicle's state onto the plan (or, with no plan, the vehicle holds where it is).
        """
        obstacles = self.obstacles.at(stamp)
        path = None
        if self.trajectory is not None:
            trajectory = self.trajectory

            def path(times: np.ndarray) -> np.ndarray:  # where the plan will have it
                return trajectory.sample_many(stamp + times)[0]

        ev: Evasion = evade(
            self.evasion,
            planned,
            position,
            velocity,
            obstacles,
            self.evading,
            acceleration,
            path,
        )
        if ev.active:
            return ev.reference, ev.weight, self._acting(ev, stamp, position)
        if not self.evading:
            return planned, 0.0, None
        if ev.constrained:  # still braking towards a wall or static obstacle: not clear yet
            self._clear_since = None
            return ev.reference, 0.0, None
        if self._clear_since is None:
            self._clear_since = stamp
        if stamp - self._clear_since < self.handback_delay - 1e-9:
            return ev.reference, 0.0, None
        # Clear for handback_delay: hand back to the plan from where the vehicle is.
        record = self._hand_back(stamp, position)
        return self.reference(stamp), 0.0, record

    def _acting(self, ev: Evasion, stamp: float, position: np.ndarray) -> EvasionStart | None:
        """The layer acts at ``stamp``: an evasive action starts (its record) or goes on
        (its closest clearance, obstacles and escapes counted)."""
        self._clear_since = None
        threat = ev.main_threat
        record = None
        if not self.evading:
            self.evading = True
            self.evasions += 1
            record = start_record(
                stamp,
                self.evasions,
                threat.name,
                threat.clearance,
                threat.effective,
                threat.closing_speed,
                position,
                TRACKING if self.trajectory is not None else HOLDING,
            )
            self._episode = {'start': stamp, 'min_clearance': threat.clearance,
                             'obstacles': [], 'escape_steps': 0}  # fmt: skip
        episode = self._episode
        episode['escape_steps'] += int(ev.escaped)
        for t in ev.threats:
            episode['min_clearance'] = min(episode['min_clearance'], t.clearance)
            if t.name not in episode['obstacles']:
                episode['obstacles'].append(t.name)
        return record

    def _hand_back(self, stamp: float, position: np.ndarray) -> EvasionEnd:
        """The evasive action ends at ``stamp``: the trajectory designed afresh from the
        vehicle onto the plan (no plan: hold where it is); its end record."""
        self.evading = False
        handback = 'hold'
        if self.plan is not None:
            try:
                self.trajectory = self._design_from_state(self.plan, stamp)
                handback = 'plan'
            except PlanRefusedError:
                handback = 'previous trajectory'
        else:
            self.hold_position = np.array([position[0], position[1], self.hold_position[2]])
        episode = self._episode or {
            'start': stamp,
            'min_clearance': math.inf,
            'obstacles': [],
            'escape_steps': 0,
        }
        record = end_record(
            stamp,
            self.evasions,
            episode['start'],
            episode['obstacles'],
            episode['min_clearance'],
            episode['escape_steps'],
            position,
            handback,
        )
        self._episode = None
        self._clear_since = None
        return record

    def on_timer(self, now: float) -> StepResult | None:
        """The stale-odometry check: a failsafe command when no good odometry came for
        ``odom_timeout``; None otherwise (or before any odometry)."""
        if self.last_good_stamp is None or not self._too_old(now - self.last_good_stamp):
            return None
        age = now - self.last_good_stamp
        return self._failsafe(now, f'no odometry for {age:.3f} s')

    def _too_old(self, age: float) -> bool:
        # Stamps are whole nanoseconds: an age of exactly odom_timeout, which float
        # subtraction can put a rounding above it, is not stale.
        return age > self.odom_timeout + STAMP_RESOLUTION

    def _failsafe(self, now: float, reason: str) -> StepResult:
        event = None
        if not self.in_failsafe:
            event = f'failsafe: {reason}'
            self.failsafe_reason = reason
            self.controller.disturbance.reset()  # no state to estimate from: start afresh
            if self.last_position is not None:
                self.hold_position = self.last_position.copy()
        out = self.controller.hover_output()
        return StepResult(out.rotor_speeds, self.reference(now), FAILSAFE, out, event)
