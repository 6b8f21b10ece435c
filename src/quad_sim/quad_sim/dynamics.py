"""Quadrotor rigid body and motors (paper eqs. 2 and 4-8), fixed-step RK4.

Model (docs/simulator.md):

- eq. 2: ``m r'' = [0 0 -m g] + R [0 0 sum F_k]`` (world frame, R body-to-world);
- eq. 4: ``F_k = kF w_k^2`` along +z_B; eq. 6: ``M_k = kM w_k^2``;
- eq. 5: ``I w' = M - w x I w`` with ``M`` the r x F moments of the rotor geometry in the
  vehicle parameters (:mod:`quad_model.mixer`); for the '+' layout (rotor 1 on +x, 2 on +y,
  3 on -x, 4 on -y) ``M = [L (F2 - F4), L (F3 - F1), M1 - M2 + M3 - M4]``. ``M_y`` follows
  r x F; the paper prints ``L (F1 - F3)`` (docs/deviations.md);
- attitude as a unit quaternion, ``q' = q (x) [0, w] / 2``, renormalized after each step;
- motors first order: ``w_k' = km (w_cmd,k - w_k)``, commands clipped to the speed limits.

The integrator works on a flat tuple of 17 floats (:data:`STATE_LAYOUT`) with plain-float
arithmetic: on 3-vectors, a numpy call costs more than the arithmetic it does, and the
simulator must run many times faster than real time. :class:`QuadState` (numpy arrays,
rotation matrix) is the interface.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from quad_model.mixer import rotor_wrench
from quad_model.rotation import (
    euler_zxy,
    quaternion_from_rotation,
    rotation_from_quaternion,
    rotation_matrix_zxy,
)
from quad_model.vehicle import VehicleParams

STATE_LAYOUT = (
    'x', 'y', 'z', 'vx', 'vy', 'vz', 'qx', 'qy', 'qz', 'qw',
    'p', 'q', 'r', 'w1', 'w2', 'w3', 'w4',
)  # fmt: skip
"""Order of the flat state: world position (m), world velocity (m/s), quaternion
body-to-world ``[x, y, z, w]``, body rates (rad/s), rotor speeds (rad/s)."""

STATE_SIZE = len(STATE_LAYOUT)


@dataclass
class QuadState:
    """The vehicle's state; all arrays are float numpy arrays, SI units.

    position, velocity: world frame (3,), m and m/s. rotation: (3, 3) body-to-world (eq. 1).
    body_rates: [p, q, r] in the body frame, rad/s. rotor_speeds: (4,), rad/s.
    """

    position: np.ndarray = field(default_factory=lambda: np.zeros(3))
    velocity: np.ndarray = field(default_factory=lambda: np.zeros(3))
    rotation: np.ndarray = field(default_factory=lambda: np.eye(3))
    body_rates: np.ndarray = field(default_factory=lambda: np.zeros(3))
    rotor_speeds: np.ndarray = field(default_factory=lambda: np.zeros(4))

    def __post_init__(self) -> None:
        self.position = np.array(self.position, dtype=float).reshape(3)
        self.velocity = np.array(self.velocity, dtype=float).reshape(3)
        self.rotation = np.array(self.rotation, dtype=float).reshape(3, 3)
        self.body_rates = np.array(self.body_rates, dtype=float).reshape(3)
        self.rotor_speeds = np.array(self.rotor_speeds, dtype=float).reshape(4)

    @classmethod
    def hover(
        cls, position: Sequence[float], params: VehicleParams, yaw: float = 0.0
    ) -> QuadState:
        """At rest at ``position`` with heading ``yaw`` and every rotor at hover speed (eq. 8)."""
        return cls(
            position=position,
            rotation=rotation_matrix_zxy(0.0, 0.0, yaw),
            rotor_speeds=np.full(4, params.hover_rotor_speed),
        )

    @property
    def quaternion(self) -> np.ndarray:
        """Attitude as ``[x, y, z, w]`` (body-to-world)."""
        return quaternion_from_rotation(self.rotation)

    @property
    def euler(self) -> tuple[float, float, float]:
        """Z-X-Y Euler angles ``(roll, pitch, yaw)`` of eq. 1, rad."""
        return euler_zxy(self.rotation)

    @property
    def body_velocity(self) -> np.ndarray:
        """Linear velocity in the body frame (``R^T v``), m/s."""
        return self.rotation.T @ self.velocity

    def copy(self) -> QuadState:
        return QuadState(
            self.position, self.velocity, self.rotation, self.body_rates, self.rotor_speeds
        )

    def to_vector(self) -> tuple[float, ...]:
        """The flat state of :data:`STATE_LAYOUT`."""
        return (
            *self.position.tolist(),
            *self.velocity.tolist(),
            *self.quaternion.tolist(),
            *self.body_rates.tolist(),
            *self.rotor_speeds.tolist(),
        )

    @classmethod
    def from_vector(cls, s: Sequence[float]) -> QuadState:
        return cls(
            position=s[0:3],
            velocity=s[3:6],
            rotation=rotation_from_quaternion(np.asarray(s[6:10])),
            body_rates=s[10:13],
            rotor_speeds=s[13:17],
        )


class QuadrotorDynamics:
    """Eqs. 2 and 4-6 with first-order motors, integrated by fixed-step RK4.

    ``gravity`` overrides ``params.gravity`` (0 for torque-free tests in free space).
    """

    def __init__(self, params: VehicleParams, gravity: float | None = None) -> None:
        self.params = params.validated()
        self.gravity = params.gravity if gravity is None else float(gravity)
        self._mass = params.mass
        self._kf = params.thrust_coefficient
        self._km = params.moment_coefficient
        xy = params.rotor_xy
        self._rotor_x = tuple(float(v) for v in xy[:, 0])
        self._rotor_y = tuple(float(v) for v in xy[:, 1])
        self._directions = tuple(float(d) for d in params.rotor_directions)
        self._motor_gain = params.motor_gain
        self._ixx, self._iyy, self._izz = params.inertia
        self._w_min = params.rotor_speed_min
        self._w_max = params.rotor_speed_max
        self._rates = self._make_rates()

    def _make_rates(self, plus: bool | None = None):
        """The rates of :meth:`derivative` as a closure over the constants (fast locals).

        ``plus`` (default: whether the vehicle has the '+' layout) selects the closure
        written out for that layout, ``M = [L (F2 - F4), L (F3 - F1), M1 - M2 + M3 - M4]``,
        which is also the fastest; any other geometry takes the general one. Both give the
        same rates for the '+' layout (to rounding; ``test_dynamics.py``).
        """
        kf, km, motor = self._kf, self._km, self._motor_gain
        inv_mass, g = 1.0 / self._mass, self.gravity
        ixx, iyy, izz = self._ixx, self._iyy, self._izz
        jx, jy, jz = (izz - iyy) / ixx, (ixx - izz) / iyy, (iyy - ixx) / izz
        if self.params.is_plus_layout if plus is None else plus:
            arm = self.params.arm_length
            lx, ly, lz = arm * kf / ixx, arm * kf / iyy, km / izz

            def plus_rates(qx, qy, qz, qw, p, q, r, w1, w2, w3, w4, c1, c2, c3, c4):
                s1, s2, s3, s4 = w1 * w1, w2 * w2, w3 * w3, w4 * w4
                a = 2.0 * kf * (s1 + s2 + s3 + s4) * inv_mass
                return (
                    a * (qx * qz + qw * qy),
                    a * (qy * qz - qw * qx),
                    0.5 * a * (1.0 - 2.0 * (qx * qx + qy * qy)) - g,
                    0.5 * (qw * p + qy * r - qz * q),
                    0.5 * (qw * q + qz * p - qx * r),
                    0.5 * (qw * r + qx * q - qy * p),
                    -0.5 * (qx * p + qy * q + qz * r),
                    lx * (s2 - s4) - jx * q * r,
                    ly * (s3 - s1) - jy * r * p,
                    lz * (s1 - s2 + s3 - s4) - jz * p * q,
                    motor * (c1 - w1),
                    motor * (c2 - w2),
                    motor * (c3 - w3),
                    motor * (c4 - w4),
                )

            return plus_rates
        # Body moments over inertia per squared rotor speed, from the rotor geometry:
        # Mx = kF sum y_k w_k^2, My = -kF sum x_k w_k^2, Mz = kM sum d_k w_k^2.
        (x1, x2, x3, x4), (y1, y2, y3, y4) = self._rotor_x, self._rotor_y
        d1, d2, d3, d4 = self._directions
        lx1, lx2, lx3, lx4 = (kf * y / ixx for y in (y1, y2, y3, y4))
        ly1, ly2, ly3, ly4 = (-kf * x / iyy for x in (x1, x2, x3, x4))
        lz1, lz2, lz3, lz4 = (km * d / izz for d in (d1, d2, d3, d4))

        def rates(qx, qy, qz, qw, p, q, r, w1, w2, w3, w4, c1, c2, c3, c4):
            s1, s2, s3, s4 = w1 * w1, w2 * w2, w3 * w3, w4 * w4
            a = 2.0 * kf * (s1 + s2 + s3 + s4) * inv_mass
            return (
                a * (qx * qz + qw * qy),
                a * (qy * qz - qw * qx),
                0.5 * a * (1.0 - 2.0 * (qx * qx + qy * qy)) - g,
                0.5 * (qw * p + qy * r - qz * q),
                0.5 * (qw * q + qz * p - qx * r),
                0.5 * (qw * r + qx * q - qy * p),
                -0.5 * (qx * p + qy * q + qz * r),
                lx1 * s1 + lx2 * s2 + lx3 * s3 + lx4 * s4 - jx * q * r,
                ly1 * s1 + ly2 * s2 + ly3 * s3 + ly4 * s4 - jy * r * p,
                lz1 * s1 + lz2 * s2 + lz3 * s3 + lz4 * s4 - jz * p * q,
                motor * (c1 - w1),
                motor * (c2 - w2),
                motor * (c3 - w3),
                motor * (c4 - w4),
            )

        return rates

    # -- eqs. 4-6 -----------------------------------------------------------------------
    def rotor_wrench(self, rotor_speeds: Sequence[float]) -> tuple[float, np.ndarray]:
        """Total thrust (N, along +z_B) and body moments ``[Mx, My, Mz]`` (N m), eqs. 4-6."""
        return rotor_wrench(self.params, rotor_speeds)

    def clip_command(self, rotor_speed_cmd: Sequence[float]) -> tuple[float, float, float, float]:
        lo, hi = self._w_min, self._w_max
        c1, c2, c3, c4 = (min(max(float(c), lo), hi) for c in rotor_speed_cmd)
        return c1, c2, c3, c4

    def derivative(self, s: Sequence[float], cmd: Sequence[float]) -> tuple[float, ...]:
        """ds/dt of the flat state ``s`` under the (already clipped) rotor command ``cmd``."""
        (_, _, _, vx, vy, vz, qx, qy, qz, qw, p, q, r, w1, w2, w3, w4) = s
        c1, c2, c3, c4 = cmd
        kf = self._kf
        f1, f2, f3, f4 = kf * w1 * w1, kf * w2 * w2, kf * w3 * w3, kf * w4 * w4
        # eq. 2: thrust along the third column of R.
        a = (f1 + f2 + f3 + f4) / self._mass
        ax = a * 2.0 * (qx * qz + qw * qy)
        ay = a * 2.0 * (qy * qz - qw * qx)
        az = a * (1.0 - 2.0 * (qx * qx + qy * qy)) - self.gravity
        # Quaternion kinematics, q' = q (x) [0, w] / 2.
        dqx = 0.5 * (qw * p + qy * r - qz * q)
        dqy = 0.5 * (qw * q + qz * p - qx * r)
        dqz = 0.5 * (qw * r + qx * q - qy * p)
        dqw = -0.5 * (qx * p + qy * q + qz * r)
        # eq. 5 with r x F moments of the rotor geometry.
        ixx, iyy, izz = self._ixx, self._iyy, self._izz
        (x1, x2, x3, x4), (y1, y2, y3, y4) = self._rotor_x, self._rotor_y
        d1, d2, d3, d4 = self._directions
        mx = y1 * f1 + y2 * f2 + y3 * f3 + y4 * f4
        my = -(x1 * f1 + x2 * f2 + x3 * f3 + x4 * f4)
        mz = self._km * (d1 * w1 * w1 + d2 * w2 * w2 + d3 * w3 * w3 + d4 * w4 * w4)
        dp = (mx - (izz - iyy) * q * r) / ixx
        dq = (my - (ixx - izz) * r * p) / iyy
        dr = (mz - (iyy - ixx) * p * q) / izz
        km = self._motor_gain
        return (
            vx, vy, vz, ax, ay, az, dqx, dqy, dqz, dqw, dp, dq, dr,
            km * (c1 - w1), km * (c2 - w2), km * (c3 - w3), km * (c4 - w4),
        )  # fmt: skip

    def step_vector(
        self, s: Sequence[float], cmd: Sequence[float], dt: float, steps: int = 1
    ) -> tuple[float, ...]:
        """``steps`` RK4 steps of ``dt`` on the flat state; ``cmd`` is held (and clipped)."""
        cmd = self.clip_command(cmd)
        s = tuple(s)
        rk4 = self.rk4_step
        for _ in range(steps):
            s = rk4(s, cmd, dt)
        return s

    def rk4_step(
        self, s: Sequence[float], cmd: tuple[float, float, float, float], dt: float
    ) -> tuple[float, ...]:
        """One classical RK4 step of the flat state; ``cmd`` must be clipped already.

        The same arithmetic as :meth:`rk4_step_reference`, unrolled: the rates do not
        depend on position or velocity, and the position update folds to
        ``x + dt v + dt^2 / 6 (a1 + a2 + a3)``. About twice as fast.
        """
        x, y, z, vx, vy, vz, qx, qy, qz, qw, p, q, r, w1, w2, w3, w4 = s
        c1, c2, c3, c4 = cmd
        f = self._rates
        h = 0.5 * dt
        ax1, ay1, az1, a1, b1, c1_, d1, p1, q1, r1, m11, m21, m31, m41 = f(
            qx, qy, qz, qw, p, q, r, w1, w2, w3, w4, c1, c2, c3, c4
        )
        ax2, ay2, az2, a2, b2, c2_, d2, p2, q2, r2, m12, m22, m32, m42 = f(
            qx + h * a1, qy + h * b1, qz + h * c1_, qw + h * d1,
            p + h * p1, q + h * q1, r + h * r1,
            w1 + h * m11, w2 + h * m21, w3 + h * m31, w4 + h * m41, c1, c2, c3, c4,
        )  # fmt: skip
        ax3, ay3, az3, a3, b3, c3_, d3, p3, q3, r3, m13, m23, m33, m43 = f(
            qx + h * a2, qy + h * b2, qz + h * c2_, qw + h * d2,
            p + h * p2, q + h * q2, r + h * r2,
            w1 + h * m12, w2 + h * m22, w3 + h * m32, w4 + h * m42, c1, c2, c3, c4,
        )  # fmt: skip
        ax4, ay4, az4, a4, b4, c4_, d4, p4, q4, r4, m14, m24, m34, m44 = f(
            qx + dt * a3, qy + dt * b3, qz + dt * c3_, qw + dt * d3,
            p + dt * p3, q + dt * q3, r + dt * r3,
            w1 + dt * m13, w2 + dt * m23, w3 + dt * m33, w4 + dt * m43, c1, c2, c3, c4,
        )  # fmt: skip
        k = dt / 6.0
        kk = dt * k
        nqx = qx + k * (a1 + 2.0 * (a2 + a3) + a4)
        nqy = qy + k * (b1 + 2.0 * (b2 + b3) + b4)
        nqz = qz + k * (c1_ + 2.0 * (c2_ + c3_) + c4_)
        nqw = qw + k * (d1 + 2.0 * (d2 + d3) + d4)
        # Keep the attitude a unit quaternion, and the rotors inside their limits.
        inv = 1.0 / math.sqrt(nqx * nqx + nqy * nqy + nqz * nqz + nqw * nqw)
        lo, hi = self._w_min, self._w_max
        n1 = w1 + k * (m11 + 2.0 * (m12 + m13) + m14)
        n2 = w2 + k * (m21 + 2.0 * (m22 + m23) + m24)
        n3 = w3 + k * (m31 + 2.0 * (m32 + m33) + m34)
        n4 = w4 + k * (m41 + 2.0 * (m42 + m43) + m44)
        return (
            x + dt * vx + kk * (ax1 + ax2 + ax3),
            y + dt * vy + kk * (ay1 + ay2 + ay3),
            z + dt * vz + kk * (az1 + az2 + az3),
            vx + k * (ax1 + 2.0 * (ax2 + ax3) + ax4),
            vy + k * (ay1 + 2.0 * (ay2 + ay3) + ay4),
            vz + k * (az1 + 2.0 * (az2 + az3) + az4),
            nqx * inv, nqy * inv, nqz * inv, nqw * inv,
            p + k * (p1 + 2.0 * (p2 + p3) + p4),
            q + k * (q1 + 2.0 * (q2 + q3) + q4),
            r + k * (r1 + 2.0 * (r2 + r3) + r4),
            lo if n1 < lo else (hi if n1 > hi else n1),
            lo if n2 < lo else (hi if n2 > hi else n2),
            lo if n3 < lo else (hi if n3 > hi else n3),
            lo if n4 < lo else (hi if n4 > hi else n4),
        )  # fmt: skip

    def rk4_step_reference(
        self, s: Sequence[float], cmd: tuple[float, float, float, float], dt: float
    ) -> tuple[float, ...]:
        """Textbook RK4 on :meth:`derivative` (readable; the tests hold rk4_step to it)."""
        f = self.derivative
        h2, h6 = 0.5 * dt, dt / 6.0
        k1 = f(s, cmd)
        k2 = f([a + h2 * b for a, b in zip(s, k1, strict=True)], cmd)
        k3 = f([a + h2 * b for a, b in zip(s, k2, strict=True)], cmd)
        k4 = f([a + dt * b for a, b in zip(s, k3, strict=True)], cmd)
        n = [
            a + h6 * (b1 + 2.0 * (b2 + b3) + b4)
            for a, b1, b2, b3, b4 in zip(s, k1, k2, k3, k4, strict=True)
        ]
        qx, qy, qz, qw = n[6:10]
        inv = 1.0 / math.sqrt(qx * qx + qy * qy + qz * qz + qw * qw)
        n[6:10] = (qx * inv, qy * inv, qz * inv, qw * inv)
        for i in range(13, 17):
            n[i] = min(max(n[i], self._w_min), self._w_max)
        return tuple(n)

    def step(
        self, state: QuadState, rotor_speed_cmd: Sequence[float], dt: float, steps: int = 1
    ) -> QuadState:
        """Advance ``state`` by ``steps`` RK4 steps of ``dt`` s under a held rotor command."""
        return QuadState.from_vector(
            self.step_vector(state.to_vector(), rotor_speed_cmd, dt, steps)
        )

    def hover_state(self, position: Sequence[float], yaw: float = 0.0) -> QuadState:
        return QuadState.hover(position, self.params, yaw)
