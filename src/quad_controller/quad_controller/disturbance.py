"""Disturbance rejection for eq. 11, beyond the paper (docs/controller.md, 'Disturbance
rejection'; docs/deviations.md, 'Controller').

The paper's position loop is a pure PD: a steady force (a wind's drag) leaves a steady
offset, ``d / kp``. Two ways to take it out, each an acceleration added to eq. 11's
command (world frame, m/s^2, each axis within ``limit``):

- ``integral``: ``ki * integral of (r_T - r) dt``. Anti-windup: the integral is clamped
  (``|ki I| <= limit`` per axis), and an axis is not integrated while the previous command
  was saturated on it (the tilt limit, or the vertical limits) in the direction its error
  would push the integral.
- ``observer``: an estimate of the disturbance acceleration ``d`` fed forward (``-d_hat``).
  Per axis, with ``a_p`` the acceleration the commanded thrust gives at the measured
  attitude (``F / m`` along R's third column, less g): ``v_hat' = a_p + d_hat +
  l1 (v - v_hat)``, ``d_hat' = l2 (v - v_hat)``, ``l1 = 2 w_o``, ``l2 = w_o^2`` (a double
  pole at ``-w_o``, ``observer_bandwidth``). It reads the attitude the vehicle has, not
  the one asked for, so a saturated command does not wind it up.

``none`` is the paper's PD: :class:`DisturbanceRejection` then adds nothing and keeps no
state. Steps further apart than ``MAX_GAP`` (a failsafe, lost odometry) restart the state.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from apf_common.settings import setting, settings_of
from apf_world.flight_settings import DISTURBANCE_REJECTIONS, INTEGRAL, NO_REJECTION, OBSERVER

MAX_GAP = 0.2  # s: a longer gap between two steps restarts the integral and the estimate
FROM_SCENARIO = 'scenario'  # the node's parameter: the scenario's controller key decides


@dataclass(frozen=True)
class DisturbanceSettings:
    """The disturbance rejection and its gains (node parameters ``disturbance_<name>``)."""

    rejection: str = field(default=NO_REJECTION)  # one of DISTURBANCE_REJECTIONS
    integral_gain: float = setting(
        0.3,
        'integral: ki of the position error (stable with kp = kd = 1 below 1)',
        min=0.0,
        max=10.0,
        unit='1/s^3',
    )
    observer_bandwidth: float = setting(
        8.0,
        "observer: the estimate's double pole",
        min=0.1,
        max=30.0,
        unit='rad/s',
    )
    limit: float = setting(
        3.0,
        'the largest acceleration the integral or the estimate adds, per axis',
        min=0.0,
        max=20.0,
        unit='m/s^2',
    )

    def validated(self) -> DisturbanceSettings:
        if self.rejection not in DISTURBANCE_REJECTIONS:
            names = ', '.join(DISTURBANCE_REJECTIONS)
            got = self.rejection
            raise ValueError(f'disturbance_rejection: expected one of {names}, got {got!r}')
        for name in ('integral_gain', 'observer_bandwidth', 'limit'):
            value = getattr(self, name)
            if not math.isfinite(value) or value < 0.0:
                raise ValueError(f'disturbance_{name}: must be finite and >= 0, got {value}')
        if self.rejection == OBSERVER and self.observer_bandwidth <= 0.0:
            raise ValueError('disturbance_observer_bandwidth: must be positive')
        return self


def chosen_settings(
    given: str, scenario_rejection: str | None, **gains: float
) -> DisturbanceSettings:
    """The settings of the node's ``disturbance_rejection`` parameter ``given``:
    ``FROM_SCENARIO`` takes the scenario's (``scenario_rejection``; None: the paper's PD)."""
    rejection = given
    if given == FROM_SCENARIO:
        rejection = scenario_rejection or NO_REJECTION
    return DisturbanceSettings(rejection, **gains).validated()


def scenario_decides(parameters: Mapping[str, Any]) -> bool:
    """Whether a node's ``disturbance_rejection`` parameter leaves it to the scenario."""
    return parameters['disturbance_rejection'] == FROM_SCENARIO


def settings_from_parameters(parameters: Mapping[str, Any], scenario: Any) -> DisturbanceSettings:
    """The settings of a node's ``disturbance_*`` parameters and its scenario
    (``apf_world.scenario.Scenario`` or None; :func:`chosen_settings`)."""
    given = None if scenario is None else scenario.controller.disturbance_rejection
    gains = {name: parameters[f'disturbance_{name}'] for name in settings_of(DisturbanceSettings)}
    return chosen_settings(parameters['disturbance_rejection'], given, **gains)


class DisturbanceRejection:
    """The state of the chosen rejection: :meth:`correction` before each command,
    :meth:`applied` after it."""

    def __init__(self, settings: DisturbanceSettings, mass: float, gravity: float) -> None:
        self.settings = settings.validated()
        self.mass = float(mass)
        self.gravity = float(gravity)
        self.integral = np.zeros(3)  # integral: m s
        self.estimate = np.zeros(3)  # observer: d_hat, m/s^2
        self._velocity = np.zeros(3)  # observer: v_hat
        self._stamp: float | None = None
        self._thrust = self.mass * self.gravity  # the last commanded thrust, N
        self._saturated = np.zeros(3)  # per axis: +1 / -1 saturated high / low, 0 not

    @property
    def active(self) -> bool:
        return self.settings.rejection != NO_REJECTION

    def reset(self) -> None:
        """Forget the integral and the estimate (a failsafe, a restart)."""
        self.integral[:] = 0.0
        self.estimate[:] = 0.0
        self._stamp = None
        self._thrust = self.mass * self.gravity
        self._saturated[:] = 0.0

    def correction(
        self,
        stamp: float | None,
        error: np.ndarray,
        velocity: np.ndarray,
        rotation: np.ndarray,
    ) -> np.ndarray:
        """The acceleration to add to eq. 11's command at ``stamp`` (sim s; None: no
        update, the last correction) for the position ``error`` ``r_T - r``, the measured
        ``velocity`` and body-to-world ``rotation``."""
        s = self.settings
        if s.rejection == NO_REJECTION:
            return np.zeros(3)
        dt = 0.0
        if stamp is not None:
            if self._stamp is None or not 0.0 <= stamp - self._stamp <= MAX_GAP:
                self.reset()
                self._velocity = np.array(velocity, dtype=float)
            else:
                dt = stamp - self._stamp
            self._stamp = stamp
        if s.rejection == INTEGRAL:
            return self._integral(dt, np.asarray(error, dtype=float))
        return self._observe(dt, np.asarray(velocity, dtype=float), np.asarray(rotation))

    def _integral(self, dt: float, error: np.ndarray) -> np.ndarray:
        s = self.settings
        if s.integral_gain <= 0.0:
            return np.zeros(3)
        # Conditional integration: not into a saturation the command already has.
        winding = (self._saturated != 0.0) & (np.sign(error) == self._saturated)
        self.integral += np.where(winding, 0.0, error * dt)
        bound = s.limit / s.integral_gain
        np.clip(self.integral, -bound, bound, out=self.integral)
        return s.integral_gain * self.integral

    def _observe(self, dt: float, velocity: np.ndarray, rotation: np.ndarray) -> np.ndarray:
        s = self.settings
        if dt > 0.0:
            w = s.observer_bandwidth
            thrust = self._thrust / self.mass * rotation[:, 2]
            thrust[2] -= self.gravity
            innovation = velocity - self._velocity
            self._velocity += dt * (thrust + self.estimate + 2.0 * w * innovation)
            self.estimate += dt * w * w * innovation
            np.clip(self.estimate, -s.limit, s.limit, out=self.estimate)
        return -self.estimate

    def applied(self, thrust: float, saturated: np.ndarray) -> None:
        """The command given: its thrust (N) and, per axis, the side it was saturated on
        (+1, -1; 0: not)."""
        self._thrust = float(thrust)
        self._saturated = np.asarray(saturated, dtype=float)
