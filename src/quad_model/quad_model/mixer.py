"""The rotor mixer of eq. 9 and its inverse, from the vehicle's rotor geometry.

Rotor k at ``(x_k, y_k)`` in the body frame pushes ``F_k = kF w_k^2`` along +z_B (eq. 4)
and exerts the drag moment ``d_k kM w_k^2`` about +z_B (eq. 6, ``d_k`` its
``rotor_directions`` sign). With ``r x F`` the wrench is linear in the squared speeds:

    [F, Mx, My, Mz] = A w^2,   A = [[kF ...], [kF y_k ...], [-kF x_k ...], [kM d_k ...]].

:func:`rotor_wrench` is that map (the simulator's rotors); :class:`Mixer` inverts it (the
controller's eq. 9), with saturation at the speed limits.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from quad_model.vehicle import VehicleParams

EQ9_MATRIX = np.array(
    [
        [1.0, 0.0, -1.0, 1.0],
        [1.0, 1.0, 0.0, -1.0],
        [1.0, 0.0, 1.0, 1.0],
        [1.0, -1.0, 0.0, -1.0],
    ]
)
"""Eq. 9 as printed: columns w_H + dw_F, dw_phi, dw_theta, dw_psi (a product, not '+')."""


def allocation_matrix(params: VehicleParams) -> np.ndarray:
    """``A`` (4, 4) with ``[F, Mx, My, Mz] = A w^2`` for the vehicle's rotor geometry."""
    kf, km = params.thrust_coefficient, params.moment_coefficient
    xy = params.rotor_xy
    directions = np.asarray(params.rotor_directions, dtype=float)
    return np.array(
        [
            [kf, kf, kf, kf],
            [kf * y for y in xy[:, 1]],
            [-kf * x for x in xy[:, 0]],
            [km * d for d in directions],
        ]
    )


def rotor_wrench(params: VehicleParams, rotor_speeds: Sequence[float]) -> tuple[float, np.ndarray]:
    """Total thrust (N, along +z_B) and body moments ``[Mx, My, Mz]`` (N m) of four rotor
    speeds (rad/s), eqs. 4-6: the inverse of the mixer."""
    w = np.asarray(rotor_speeds, dtype=float)
    wrench = allocation_matrix(params) @ (w * w)
    return float(wrench[0]), wrench[1:]


class Mixer:
    """Eq. 9: rotor speeds from ``w_H + dw_F, dw_phi, dw_theta, dw_psi``, exact in r x F.

    Squared speeds solve ``[F, Mx, My, Mz] = A w^2`` (:func:`allocation_matrix`; for the '+'
    layout ``F = kF sum w^2``, ``Mx = L kF (w2^2 - w4^2)``, ``My = L kF (w3^2 - w1^2)``,
    ``Mz = kM (w1^2 - w2^2 + w3^2 - w4^2)``, docs/interfaces.md, 'Physics conventions').
    :func:`rotor_wrench` is its inverse.
    Saturation keeps the thrust first, then roll and pitch (scaled together, keeping their
    direction), then yaw.
    """

    def __init__(self, params: VehicleParams) -> None:
        self.params = params
        self.allocation = allocation_matrix(params)
        self._inverse = np.linalg.inv(self.allocation)
        self.hover_speed = params.hover_rotor_speed
        self._w2_min = params.rotor_speed_min**2
        self._w2_max = params.rotor_speed_max**2

    def wrench_from_deviations(self, deviations: np.ndarray) -> np.ndarray:
        """``[F, Mx, My, Mz]`` that eq. 9 stands for, to first order about w_H."""
        dw_f, dw_phi, dw_theta, dw_psi = deviations
        p, w_h = self.params, self.hover_speed
        kf, km, arm = p.thrust_coefficient, p.moment_coefficient, p.arm_length
        thrust = p.mass * p.gravity + 8.0 * kf * w_h * dw_f
        return np.array(
            [thrust, 4 * arm * kf * w_h * dw_phi, 4 * arm * kf * w_h * dw_theta,
             8 * km * w_h * dw_psi]
        )  # fmt: skip

    def speeds_from_wrench(self, wrench: np.ndarray) -> np.ndarray:
        """Rotor speeds (rad/s) that give ``[F, Mx, My, Mz]``, saturated to the limits."""
        wrench = np.asarray(wrench, dtype=float)
        if not np.all(np.isfinite(wrench)):
            return np.full(4, self.hover_speed)
        lo, hi = self._w2_min, self._w2_max
        base = np.clip(self._inverse[:, 0] * wrench[0], lo, hi)  # thrust alone: equal rotors
        tilt = self._inverse[:, 1:3] @ wrench[1:3]
        yaw = self._inverse[:, 3] * wrench[3]
        w2 = base + _feasible_scale(base, tilt, lo, hi) * tilt
        w2 = w2 + _feasible_scale(w2, yaw, lo, hi) * yaw
        return np.sqrt(np.clip(w2, lo, hi))

    def speeds(self, deviations: np.ndarray) -> np.ndarray:
        """Eq. 9: ``[dw_F, dw_phi, dw_theta, dw_psi]`` (rad/s) to four rotor speeds."""
        return self.speeds_from_wrench(self.wrench_from_deviations(deviations))

    def speeds_linear(self, deviations: np.ndarray) -> np.ndarray:
        """Eq. 9 exactly as printed (linear in the deviations), for comparison."""
        dw_f, dw_phi, dw_theta, dw_psi = deviations
        return EQ9_MATRIX @ np.array([self.hover_speed + dw_f, dw_phi, dw_theta, dw_psi])


def _feasible_scale(base: np.ndarray, delta: np.ndarray, lo: float, hi: float) -> float:
    """Largest s in [0, 1] with ``lo <= base + s delta <= hi`` elementwise (base inside)."""
    s = 1.0
    for b, d in zip(base, delta, strict=True):
        if d > 0.0 and b + d > hi:
            s = min(s, (hi - b) / d)
        elif d < 0.0 and b + d < lo:
            s = min(s, (lo - b) / d)
    return max(0.0, s)
