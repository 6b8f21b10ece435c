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
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from quad_controller.control import ControlOutput, NestedPDController
from quad_controller.trajectory import (
    ReferencePoint,
    Trajectory,
    TrajectoryLimits,
    clean_waypoints,
    design_trajectory,
    tail_from_nearest,
)
from quad_model.rotation import euler_zxy
from quad_model.vehicle import VehicleParams

TRACKING = 'tracking'  # flying the trajectory (or holding where it ends)
HOLDING = 'holding'  # no plan yet: holding the first good position
FAILSAFE = 'failsafe'  # odometry unusable: open-loop hover


@dataclass(frozen=True)
class StepResult:
    """What to publish: rotor speeds (rad/s), the reference now, the mode, and an event
    (``'failsafe: <reason>'`` when the failsafe engages, ``'resumed'`` when it clears)."""

    rotor_speeds: np.ndarray
    reference: ReferencePoint
    mode: str
    output: ControlOutput
    event: str | None = None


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
    ) -> None:
        self.params = params.validated()
        self.limits = (limits or TrajectoryLimits()).validated()
        self.controller = controller or NestedPDController(self.params)
        self.odom_timeout = float(odom_timeout)
        self.plan: np.ndarray | None = None
        self.trajectory: Trajectory | None = None
        self.yaw: float | None = None
        self.hold_position: np.ndarray | None = None
        self.last_good_stamp: float | None = None
        self.last_position: np.ndarray | None = None
        self.failsafe_reason: str | None = None
        self.replans = 0

    @property
    def in_failsafe(self) -> bool:
        return self.failsafe_reason is not None

    # -- plan ---------------------------------------------------------------------------
    def set_plan(self, waypoints: np.ndarray, now: float) -> Trajectory | None:
        """Take a new plan (N, 3). In flight the trajectory is replanned from the current
        reference (no jump); before the first good odometry it waits for it."""
        self.plan = clean_waypoints(waypoints)
        if self.last_position is None or self.in_failsafe:
            return None  # designed when good odometry comes (on_odometry)
        if self.trajectory is None:
            self.trajectory = design_trajectory(
                self.plan, self.limits, start_position=self.hold_position,
                start_time=now, yaw=self.yaw,
            )  # fmt: skip
        else:
            self.trajectory = self.trajectory.replanned(self.plan, now)
            self.replans += 1
        return self.trajectory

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
        if now - stamp > self.odom_timeout:
            return self._failsafe(now, f'stale odometry ({now - stamp:.3f} s old)')
        event = None
        position = np.asarray(position, dtype=float)
        if self.in_failsafe:
            event = 'resumed'
            self.failsafe_reason = None
            self.trajectory = None
            if self.plan is not None:
                # From the hold position at rest through what is left of the plan.
                tail = tail_from_nearest(self.plan, self.hold_position)
                self.trajectory = design_trajectory(
                    tail, self.limits, start_position=self.hold_position, start_time=stamp,
                    yaw=self.yaw,
                )  # fmt: skip
        if self.last_position is None:
            self.yaw = euler_zxy(rotation)[2]
            self.hold_position = position.copy()
        self.last_good_stamp = stamp
        self.last_position = position.copy()
        if self.trajectory is None and self.plan is not None:
            self.trajectory = design_trajectory(
                self.plan, self.limits, start_position=position, start_time=stamp, yaw=self.yaw
            )
        ref = self.reference(stamp)
        out = self.controller.compute(ref, position, velocity, rotation, body_rates)
        mode = TRACKING if self.trajectory is not None else HOLDING
        return StepResult(out.rotor_speeds, ref, mode, out, event)

    def on_timer(self, now: float) -> StepResult | None:
        """The stale-odometry check: a failsafe command when no good odometry came for
        ``odom_timeout``; None otherwise (or before any odometry)."""
        if self.last_good_stamp is None or now - self.last_good_stamp <= self.odom_timeout:
            return None
        age = now - self.last_good_stamp
        return self._failsafe(now, f'no odometry for {age:.3f} s')

    def _failsafe(self, now: float, reason: str) -> StepResult:
        event = None
        if not self.in_failsafe:
            event = f'failsafe: {reason}'
            self.failsafe_reason = reason
            if self.last_position is not None:
                self.hold_position = self.last_position.copy()
        out = self.controller.hover_output()
        return StepResult(out.rotor_speeds, self.reference(now), FAILSAFE, out, event)
