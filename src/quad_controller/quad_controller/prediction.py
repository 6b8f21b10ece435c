"""The odometry predicted over its age, beyond the paper (docs/controller.md, 'Delay
compensation').

Odometry measured at ``stamp`` and answered at ``now`` is ``now - stamp`` old, and the
command it gives acts on the vehicle as it is at ``now``. The controller knows what it
commanded meanwhile, so :class:`StatePredictor` integrates the rigid body (thrust along
z_B, the rotors' moments, gravity and the disturbance acceleration the observer has
estimated) from the measured state over the age, with the rotor speeds its model of the
motors' lag (Table II's ``w' = km (w_cmd - w)``, each command held from when it was sent)
says the rotors had: a Smith predictor. The position and velocity are predicted with the
attitude and the body rates, and the reference is taken as far ahead
(:func:`reference_ahead`), so the vehicle is where the reference of a time is at that
time. Ages beyond the predictor's ``horizon`` are predicted over the horizon only.
"""

from __future__ import annotations

import math
from collections import deque

import numpy as np

from quad_controller.trajectory import ReferencePoint
from quad_model.mixer import rotor_wrench
from quad_model.vehicle import VehicleParams

STEP = 0.005  # s: the integration's longest step
HISTORY = 0.2  # s of commands kept, the longest horizon: twice the odometry timeout


def _rotation_step(rotation: np.ndarray, turn: np.ndarray) -> np.ndarray:
    """``rotation`` turned by the body-frame rotation vector ``turn`` (rad, Rodrigues)."""
    angle = float(np.linalg.norm(turn))
    if angle < 1e-12:
        return rotation
    k = turn / angle
    kx = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    return rotation @ (np.eye(3) + math.sin(angle) * kx + (1.0 - math.cos(angle)) * kx @ kx)


def lagged_speeds(
    speeds: np.ndarray, command: np.ndarray, motor_gain: float, elapsed: float
) -> np.ndarray:
    """The rotor speeds ``elapsed`` s after ``speeds`` with ``command`` held: Table II's
    first-order lag ``w' = km (w_cmd - w)``, solved exactly."""
    return command + (speeds - command) * math.exp(-motor_gain * elapsed)


def reference_ahead(ref: ReferencePoint, seconds: float) -> ReferencePoint:
    """``ref`` carried ``seconds`` ahead along its own derivatives (its jerk held)."""
    t = seconds
    position = (
        ref.position + t * ref.velocity + t * t / 2.0 * ref.acceleration + (t**3 / 6.0 * ref.jerk)
    )
    velocity = ref.velocity + t * ref.acceleration + t * t / 2.0 * ref.jerk
    acceleration = ref.acceleration + t * ref.jerk
    return ReferencePoint(ref.time + t, position, velocity, acceleration, ref.yaw, ref.jerk)


class StatePredictor:
    """The rotor speeds commanded lately (:meth:`sent`) and the state they lead to over an
    odometry's age (:meth:`predict`)."""

    def __init__(self, params: VehicleParams, horizon: float) -> None:
        if not 0.0 < horizon <= HISTORY:
            raise ValueError(f'odometry_prediction: {horizon} s is outside (0, {HISTORY}] s')
        self.params = params
        self.horizon = float(horizon)
        self.hover = np.full(4, params.hover_rotor_speed)
        self.inertia = np.asarray(params.inertia, dtype=float)
        # (time sent, command, the modelled rotor speeds then), oldest first.
        self._commands: deque[tuple[float, np.ndarray, np.ndarray]] = deque()

    def speeds_at(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """The modelled rotor speeds at ``t`` and the command they follow then (before any
        command kept: every rotor at the hover speed, commanded so)."""
        for sent, command, speeds in reversed(self._commands):
            if sent <= t:
                return lagged_speeds(speeds, command, self.params.motor_gain, t - sent), command
        return self.hover.copy(), self.hover.copy()

    def take_over(self, other: StatePredictor) -> None:
        """Go on from ``other``'s commands (a hand-over of the loops)."""
        self._commands = deque(other._commands)

    def thrust_at(self, t: float) -> float:
        """The thrust (N) of the command in force at ``t``: what the disturbance observer
        compares the odometry of ``t`` with."""
        return rotor_wrench(self.params, self.speeds_at(t)[1])[0]

    def sent(self, now: float, command: np.ndarray) -> None:
        """The rotor speeds commanded at ``now`` (sim s)."""
        if self._commands and not 0.0 <= now - self._commands[-1][0] <= HISTORY:
            self._commands.clear()  # a gap or time going back: the model starts again
        speeds, _ = self.speeds_at(now)
        self._commands.append((now, np.array(command, dtype=float), speeds))
        while len(self._commands) > 1 and self._commands[1][0] <= now - HISTORY:
            self._commands.popleft()

    def predict(
        self,
        stamp: float,
        now: float,
        position: np.ndarray,
        velocity: np.ndarray,
        rotation: np.ndarray,
        body_rates: np.ndarray,
        disturbance: np.ndarray,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """The state measured at ``stamp`` carried to ``now`` (at most ``horizon`` ahead);
        ``disturbance``: the acceleration estimated (world)."""
        age = min(now - stamp, self.horizon)
        if age <= 0.0:
            return position, velocity, rotation, body_rates
        p = self.params
        steps = max(1, math.ceil(age / STEP - 1e-9))
        h = age / steps
        pos = np.array(position, dtype=float)
        vel = np.array(velocity, dtype=float)
        rot = np.array(rotation, dtype=float)
        rates = np.array(body_rates, dtype=float)
        gravity = np.array([0.0, 0.0, -p.gravity]) + np.asarray(disturbance, dtype=float)
        for k in range(steps):
            speeds, _ = self.speeds_at(stamp + (k + 0.5) * h)  # midpoint rule
            thrust, moments = rotor_wrench(p, speeds)
            half = rates + 0.5 * h * self._angular_acceleration(rates, moments)
            rates = rates + h * self._angular_acceleration(half, moments)
            turned = _rotation_step(rot, half * h)
            acceleration = thrust / p.mass * (0.5 * (rot[:, 2] + turned[:, 2])) + gravity
            pos = pos + h * vel + 0.5 * h * h * acceleration
            vel = vel + h * acceleration
            rot = turned
        return pos, vel, rot, rates

    def _angular_acceleration(self, rates: np.ndarray, moments: np.ndarray) -> np.ndarray:
        """Euler's equations with the diagonal inertia: ``I w' = M - w x I w``."""
        return (moments - np.cross(rates, self.inertia * rates)) / self.inertia
