"""Odometry as a sensor, beyond the paper (docs/simulator.md, 'Odometry as a sensor'): what a
controller sees of the true state, period by period.

Called once per odometry period with the true state, the sensor measures it every
``every`` periods (its rate), loses a measurement with probability ``drop``, adds Gaussian
noise of one sigma per axis (position and velocity in the world frame, attitude as a small
rotation in the body frame, body rates) and hands each measurement out ``delay_periods``
periods later with the time it was measured as its stamp (a ROS user expects
``header.stamp`` to be the measurement time, not the publication time). Between
measurements it hands out nothing: the controller holds its last command.

The draws are a function of the seed, the stream (a fleet's vehicle index) and the period
alone: numpy's PCG64 draws twelve normal numbers and one uniform a period, in fixed blocks,
whether the period is measured, lost or not. A perfect sensor (``OdometrySettings()``)
draws nothing and hands out the true state itself, so a flight with it is the flight
without a sensor, to the bit.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass
from typing import Any

import numpy as np

from apf_world.odometry import EVERY_PERIOD, OdometrySettings
from quad_model.rotation import skew

__all__ = ['OdometryError', 'OdometrySensor', 'OdometrySettings', 'SensedOdometry']

_BLOCK = 1024  # periods of noise drawn at once: the same numbers whatever the calls
_WHOLE = 1e-6  # how close to a whole number of periods a delay or a rate's ratio must be


class OdometryError(ValueError):
    """Sensor settings that do not fit the odometry period (one line naming the key)."""


@dataclass(frozen=True)
class SensedOdometry:
    """One measurement as the controller gets it: ``stamp``, the sim time it was measured
    (s); position and velocity (world frame), body-to-world rotation, body rates."""

    stamp: float
    position: np.ndarray
    velocity: np.ndarray
    rotation: np.ndarray
    body_rates: np.ndarray


def small_rotation(phi: np.ndarray) -> np.ndarray:
    """The rotation by the rotation vector ``phi`` (rad; Rodrigues' formula)."""
    theta = math.sqrt(float(phi @ phi))
    k = skew(phi)
    if theta < 1e-12:
        return np.eye(3) + k
    return np.eye(3) + math.sin(theta) / theta * k + (1.0 - math.cos(theta)) / theta**2 * (k @ k)


def whole_periods(seconds: float, period: float, key: str) -> int:
    """``seconds`` as a whole number of odometry periods, or OdometryError naming ``key``."""
    n = seconds / period
    if abs(n - round(n)) > _WHOLE:
        raise OdometryError(
            f'{key}: {seconds:g} s is not a whole number of odometry periods ({period:g} s)'
        )
    return round(n)


def sensor_every(rate: float, period: float) -> int:
    """The odometry periods between two measurements at ``rate`` Hz (``EVERY_PERIOD``: 1),
    or OdometryError when the rate does not divide the odometry rate."""
    if rate == EVERY_PERIOD:
        return 1
    odom_rate = 1.0 / period
    if rate > odom_rate * (1.0 + _WHOLE):
        raise OdometryError(
            f'odometry.rate: {rate:g} Hz is above the odometry rate {odom_rate:g} Hz'
        )
    n = odom_rate / rate
    if abs(n - round(n)) > _WHOLE * n:
        raise OdometryError(
            f'odometry.rate: {rate:g} Hz does not divide the odometry rate {odom_rate:g} Hz'
        )
    return round(n)


def odometry_covariance(settings: OdometrySettings) -> tuple[list[float], list[float]]:
    """The 6 x 6 row-major covariances of a ``nav_msgs/Odometry`` from the noise: the pose's
    (x, y, z, rotation about x, y, z) and the twist's (linear, angular, in the body frame;
    the velocity noise is isotropic, so its covariance is the same in any frame)."""
    pose = [0.0] * 36
    twist = [0.0] * 36
    s = settings
    for i, sigma in enumerate([s.position_noise] * 3 + [s.attitude_noise] * 3):
        pose[7 * i] = sigma * sigma
    for i, sigma in enumerate([s.velocity_noise] * 3 + [s.rate_noise] * 3):
        twist[7 * i] = sigma * sigma
    return pose, twist


class OdometrySensor:
    """The sensor of one vehicle at odometry ``period`` (s): :meth:`sense` once per period,
    in order; ``stream`` separates the draws of a fleet's vehicles (their index).

    Raises OdometryError when the delay is not a whole number of periods or the rate does
    not divide the odometry rate. Counts ``measured``, ``dropped`` and ``published``.
    """

    def __init__(self, settings: OdometrySettings, period: float, stream: int = 0) -> None:
        self.settings = settings
        self.period = float(period)
        self.delay_periods = whole_periods(settings.delay, self.period, 'odometry.delay')
        self.every = sensor_every(settings.rate, self.period)
        self.perfect = settings.perfect
        self._rng = np.random.Generator(np.random.PCG64([settings.seed, stream]))
        self._normal = np.empty((0, 12))
        self._uniform = np.empty(0)
        self._pending: deque[tuple[int, SensedOdometry]] = deque()
        self.period_index = 0  # the periods sensed so far
        self.measured = self.dropped = self.published = 0

    def _draw(self) -> tuple[np.ndarray, float]:
        """This period's twelve normal numbers and one uniform."""
        i = self.period_index % _BLOCK
        if i == 0:
            self._normal = self._rng.standard_normal((_BLOCK, 12))
            self._uniform = self._rng.random(_BLOCK)
        return self._normal[i], float(self._uniform[i])

    def _measure(
        self, t: float, normal: np.ndarray, position, velocity, rotation, body_rates
    ) -> SensedOdometry:
        s = self.settings
        return SensedOdometry(
            t,
            np.asarray(position, dtype=float) + s.position_noise * normal[0:3],
            np.asarray(velocity, dtype=float) + s.velocity_noise * normal[3:6],
            np.asarray(rotation, dtype=float) @ small_rotation(s.attitude_noise * normal[6:9]),
            np.asarray(body_rates, dtype=float) + s.rate_noise * normal[9:12],
        )

    def sense(
        self,
        t: float,
        position: np.ndarray,
        velocity: np.ndarray,
        rotation: np.ndarray,
        body_rates: np.ndarray,
    ) -> SensedOdometry | None:
        """The period at sim time ``t`` with the true state: the measurement handed out now
        (stamped when it was measured), or None (nothing this period)."""
        if self.perfect:
            self.period_index += 1
            self.measured += 1
            self.published += 1
            return SensedOdometry(t, position, velocity, rotation, body_rates)
        k = self.period_index
        normal, uniform = self._draw()
        self.period_index += 1
        if k % self.every == 0:
            self.measured += 1
            if uniform < self.settings.drop:
                self.dropped += 1
            else:
                sample = self._measure(t, normal, position, velocity, rotation, body_rates)
                self._pending.append((k + self.delay_periods, sample))
        if self._pending and self._pending[0][0] <= k:
            self.published += 1
            return self._pending.popleft()[1]
        return None

    def __call__(self, t: float, odom: dict[str, Any]) -> dict[str, Any] | None:
        """The lockstep's sensor (``quad_controller.lockstep.Sensor``): the odometry of ``t``
        as a dict (stamp, position, velocity, rotation, body_rates) in, the one handed out
        now out (None: nothing)."""
        if self.perfect:
            self.sense(t, odom['position'], odom['velocity'], odom['rotation'], odom['body_rates'])
            return odom
        sample = self.sense(
            t, odom['position'], odom['velocity'], odom['rotation'], odom['body_rates']
        )
        if sample is None:
            return None
        return {
            'stamp': sample.stamp,
            'position': sample.position,
            'velocity': sample.velocity,
            'rotation': sample.rotation,
            'body_rates': sample.body_rates,
        }
