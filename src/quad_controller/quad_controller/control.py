"""The paper's nested PD loops (section III.B-C, eqs. 9-12) and the rotor mixer.

Outer loop, eq. 11: ``r''_des = r''_T + kd (r'_T - r') + kp (r_T - r)`` (Table II:
kp = kd = 1 on every axis). Eq. 12 turns the horizontal part into desired roll and pitch;
eq. 10 the vertical part into the thrust term and the attitude errors into rotor-speed
deviations; eq. 9 mixes them into four rotor speeds.

Where the printed equations disagree with eq. 1 the physics is followed
(docs/deviations.md, 'Controller'):

- eq. 12: with R of eq. 1 the thrust direction is R's third column, so about hover
  ``x'' = g (theta cos psi + phi sin psi)`` and ``y'' = g (theta sin psi - phi cos psi)``,
  hence ``theta_des = (x'' cos psi + y'' sin psi) / g`` (the paper prints ``-`` before
  the y term); ``phi_des`` is as printed.
- eq. 9 is the linearization about hover of the exact map from squared rotor speeds to
  thrust and moments. The mixer reads the four deviations as the wrench they stand for
  (``dF = 8 kF w_H dw_F``, ``Mx = 4 L kF w_H dw_phi``, ``My = 4 L kF w_H dw_theta``,
  ``Mz = 8 kM w_H dw_psi``) and solves the r x F model for the squared speeds exactly, so
  the simulator receives exactly that wrench (eq. 9's sign pattern, no second-order
  cross-coupling).
- thrust: the vertical acceleration is divided by ``cos(phi) cos(theta)`` so that a tilted
  vehicle does not sink (the paper's eq. 10 omits it; at hover the two agree).

Beyond the paper, eq. 11's command may carry a disturbance rejection
(:mod:`quad_controller.disturbance`: an integral of the position error, or a disturbance
estimate fed forward); ``none``, the default, is the paper's pure PD, bit for bit.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from quad_controller.disturbance import MAX_GAP, DisturbanceRejection, DisturbanceSettings
from quad_controller.prediction import StatePredictor, lagged_speeds, reference_ahead
from quad_controller.trajectory import ReferencePoint
from quad_model.mixer import Mixer, rotor_wrench
from quad_model.rotation import euler_zxy
from quad_model.vehicle import VehicleParams


def wrap_angle(a: float) -> float:
    """``a`` in [-pi, pi)."""
    return (a + math.pi) % (2.0 * math.pi) - math.pi


@dataclass(frozen=True)
class PositionGains:
    """Eq. 11 gains per axis (x, y, z); Table II: all 1."""

    kp: tuple[float, float, float] = (1.0, 1.0, 1.0)
    kd: tuple[float, float, float] = (1.0, 1.0, 1.0)


@dataclass(frozen=True)
class AttitudeGains:
    """Eq. 10 gains for roll, pitch, yaw: rad/s of rotor-speed deviation per rad (kp) and
    per rad/s (kd); beyond the paper, ``motor``: per rad/s of the deviation the motors
    deliver now (the controller's model of their lag), subtracted (0: the paper's loop)."""

    kp: tuple[float, float, float]
    kd: tuple[float, float, float]
    motor: tuple[float, float, float] = (0.0, 0.0, 0.0)


def attitude_plant_gains(params: VehicleParams) -> np.ndarray:
    """b in ``phi'' = b dw_phi`` etc. about hover ((rad/s^2) per (rad/s)), roll/pitch/yaw.

    From the mixer's wrench: ``Mx = 4 L kF w_H dw_phi``, ``My = 4 L kF w_H dw_theta``,
    ``Mz = 8 kM w_H dw_psi``, divided by the inertia.
    """
    w_h = params.hover_rotor_speed
    ixx, iyy, izz = params.inertia
    arm, kf, km = params.arm_length, params.thrust_coefficient, params.moment_coefficient
    return np.array([4 * arm * kf * w_h / ixx, 4 * arm * kf * w_h / iyy, 8 * km * w_h / izz])


def attitude_gains_from_poles(
    params: VehicleParams,
    bandwidth: float = 6.0,
    damping: float = 0.7,
    yaw_bandwidth: float = 3.0,
    yaw_damping: float = 0.7,
    motor_pole: float = 0.0,
) -> AttitudeGains:
    """Eq. 10 gains that place the linearized attitude loop's poles.

    Per axis, motor lag included (``w' = km (w_cmd - w)``): the plant from the speed
    deviation to the angle is ``b km / (s^2 (s + km))``; with ``dw = kp e - kd rate`` the
    closed loop is ``s^3 + km s^2 + b km kd s + b km kp``. Its s^2 coefficient is fixed at
    km, so the poles are a pair ``(bandwidth, damping)`` and a real pole at
    ``km - 2 damping bandwidth`` (which must be > 0).

    ``motor_pole`` > 0 (beyond the paper): roll and pitch also feed back the deviation the
    motors deliver, ``dw = kp e - kd rate - ka dw_motor``, so the s^2 coefficient is
    ``km (1 + ka)`` and the real pole is placed at ``motor_pole`` too (yaw as before).
    """
    b = attitude_plant_gains(params)
    km = params.motor_gain
    kp, kd, ka = [], [], []
    for axis in range(3):
        wn, zeta = (bandwidth, damping) if axis < 2 else (yaw_bandwidth, yaw_damping)
        placed = axis < 2 and motor_pole > 0.0
        third = motor_pole if placed else km - 2.0 * zeta * wn
        if wn <= 0.0 or zeta <= 0.0 or third <= 0.0:
            raise ValueError(
                f'attitude poles: need 0 < 2 damping bandwidth < motor_gain = {km}, '
                f'got bandwidth {wn}, damping {zeta}'
            )
        kd.append((wn * wn + 2.0 * zeta * wn * third) / (b[axis] * km))
        kp.append(wn * wn * third / (b[axis] * km))
        ka.append((2.0 * zeta * wn + third) / km - 1.0 if placed else 0.0)
    return AttitudeGains(*(tuple(float(v) for v in gains) for gains in (kp, kd, ka)))


def attitude_closed_loop_poles(params: VehicleParams, gains: AttitudeGains) -> list[np.ndarray]:
    """Roots of ``s^3 + km (1 + ka) s^2 + b km kd s + b km kp`` for roll, pitch and yaw."""
    b = attitude_plant_gains(params)
    km = params.motor_gain
    return [
        np.roots([1.0, km * (1.0 + gains.motor[i]), b[i] * km * gains.kd[i],
                  b[i] * km * gains.kp[i]])
        for i in range(3)
    ]  # fmt: skip


def commanded_acceleration(
    ref: ReferencePoint, position: np.ndarray, velocity: np.ndarray, gains: PositionGains
) -> np.ndarray:
    """Eq. 11 solved for the command: ``r''_T + kd (r'_T - r') + kp (r_T - r)`` (world)."""
    kp = np.asarray(gains.kp)
    kd = np.asarray(gains.kd)
    return ref.acceleration + kd * (ref.velocity - velocity) + kp * (ref.position - position)


def desired_roll_pitch(
    acc_x: float, acc_y: float, yaw: float, gravity: float
) -> tuple[float, float]:
    """Eq. 12, corrected for eq. 1: ``(phi_des, theta_des)`` in rad.

    ``phi_des = (x'' sin psi - y'' cos psi) / g``; ``theta_des = (x'' cos psi + y'' sin psi) / g``.
    """
    s, c = math.sin(yaw), math.cos(yaw)
    return (acc_x * s - acc_y * c) / gravity, (acc_x * c + acc_y * s) / gravity


@dataclass(frozen=True)
class ControlOutput:
    """One step of the nested loops: the rotor speeds and what led to them."""

    rotor_speeds: np.ndarray  # rad/s, (4,)
    acceleration_cmd: np.ndarray  # eq. 11, world, m/s^2
    roll_des: float
    pitch_des: float
    deviations: np.ndarray  # [dw_F, dw_phi, dw_theta, dw_psi], rad/s (eq. 10)
    wrench: np.ndarray = field(default_factory=lambda: np.zeros(4))  # [F, Mx, My, Mz]
    # The disturbance rejection's part of acceleration_cmd (before the limits), m/s^2.
    disturbance: np.ndarray = field(default_factory=lambda: np.zeros(3))


class MotorModel:
    """The controller's model of its motors' lag (``w' = km (w_cmd - w)``, the command held
    over each step): the roll and pitch deviations (rad/s, eq. 10's units) the rotors
    deliver now, for the attitude loop's ``motor`` feedback. A gap longer than ``MAX_GAP``
    (a failsafe's hover, a restart) starts it again at the hover speed."""

    def __init__(self, params: VehicleParams) -> None:
        self.params = params
        self.hover = np.full(4, params.hover_rotor_speed)
        self.speeds = self.hover.copy()
        self.command = self.hover.copy()
        self._stamp: float | None = None
        w_h = params.hover_rotor_speed
        self._per_moment = 1.0 / (4.0 * params.arm_length * params.thrust_coefficient * w_h)

    def advance(self, stamp: float | None) -> None:
        """The speeds at ``stamp`` (None: as they were)."""
        if stamp is None:
            return
        if self._stamp is None or not 0.0 <= stamp - self._stamp <= MAX_GAP:
            self.speeds = self.hover.copy()
            self.command = self.hover.copy()
        else:
            elapsed = stamp - self._stamp
            self.speeds = lagged_speeds(self.speeds, self.command, self.params.motor_gain, elapsed)
        self._stamp = stamp

    def deviations(self) -> tuple[float, float]:
        """The roll and pitch deviations the rotors deliver now."""
        moments = rotor_wrench(self.params, self.speeds)[1]
        return float(moments[0] * self._per_moment), float(moments[1] * self._per_moment)


class NestedPDController:
    """Eqs. 10-12 around the mixer of eq. 9.

    ``max_tilt`` bounds the desired roll and pitch (rad); the vertical acceleration command
    is kept within ``[-max_descent_acceleration, max_climb_acceleration]``.
    ``disturbance``: the rejection added to eq. 11 (None: the paper's PD); it keeps
    state, updated by the ``stamp`` given to :meth:`compute`. ``prediction`` (s, beyond the
    paper, :mod:`quad_controller.prediction`): > 0, the loops answer the state predicted
    from the odometry's stamp to the ``now`` given to :meth:`compute`, at most this far
    ahead; 0: the state as measured, the paper's loops.
    """

    def __init__(
        self,
        params: VehicleParams,
        position_gains: PositionGains | None = None,
        attitude_gains: AttitudeGains | None = None,
        max_tilt: float = 0.35,
        max_climb_acceleration: float = 5.0,
        max_descent_acceleration: float = 5.0,
        tilt_compensation: bool = True,
        rate_feedforward: bool = True,
        disturbance: DisturbanceSettings | None = None,
        prediction: float = 0.0,
    ) -> None:
        self.params = params.validated()
        self.position_gains = position_gains or PositionGains()
        self.attitude_gains = attitude_gains or attitude_gains_from_poles(self.params)
        self.mixer = Mixer(self.params)
        self.max_tilt = max_tilt
        self.max_climb = max_climb_acceleration
        self.max_descent = min(max_descent_acceleration, 0.9 * self.params.gravity)
        self.tilt_compensation = tilt_compensation
        self.rate_feedforward = rate_feedforward
        w_h = self.params.hover_rotor_speed
        self._dw_f_per_acc = self.params.mass / (8.0 * self.params.thrust_coefficient * w_h)
        self.disturbance = DisturbanceRejection(
            disturbance or DisturbanceSettings(), self.params.mass, self.params.gravity
        )
        # Beyond the paper: the motors' lag fed back in the attitude loop (AttitudeGains.motor).
        feedback = any(self.attitude_gains.motor)
        self.motors = MotorModel(self.params) if feedback else None
        self.predictor = StatePredictor(self.params, prediction) if prediction > 0.0 else None

    def hover_output(self) -> ControlOutput:
        """Every rotor at w_H: exactly m g of thrust, no moment (eqs. 7-8)."""
        p = self.params
        return ControlOutput(
            np.full(4, p.hover_rotor_speed), np.zeros(3), 0.0, 0.0, np.zeros(4),
            np.array([p.mass * p.gravity, 0.0, 0.0, 0.0]),
        )  # fmt: skip

    def _motor_feedback(self, dw_phi: float, dw_theta: float) -> tuple[float, float]:
        """Roll and pitch deviations less ``ka`` times what the modelled motors deliver."""
        ka = self.attitude_gains.motor
        delivered = self.motors.deviations()
        return dw_phi - ka[0] * delivered[0], dw_theta - ka[1] * delivered[1]

    def _correction(
        self,
        ref: ReferencePoint,
        position: np.ndarray,
        velocity: np.ndarray,
        rotation: np.ndarray,
        stamp: float | None,
        predicting: bool,
    ) -> np.ndarray | None:
        """The disturbance rejection's part of eq. 11's command (None: none), on the state
        as measured (the estimate's own clock); with the predictor, against the thrust in
        force when the odometry was measured."""
        if not self.disturbance.active:
            return None
        error = np.asarray(ref.position) - position
        thrust = self.predictor.thrust_at(stamp) if predicting else None
        return self.disturbance.correction(stamp, error, velocity, rotation, thrust)

    def _predicted(
        self, ref: ReferencePoint, stamp: float, now: float, *state: np.ndarray
    ) -> tuple:
        """The reference and the state (position, velocity, rotation, body rates) at
        ``now``: the loops answer the vehicle as it is when the command reaches it."""
        predicted = self.predictor.predict(stamp, now, *state, self.disturbance.estimate)
        ahead = min(now - stamp, self.predictor.horizon)
        return (reference_ahead(ref, ahead) if ahead > 0.0 else ref, *predicted)

    def compute(
        self,
        ref: ReferencePoint,
        position: np.ndarray,
        velocity: np.ndarray,
        rotation: np.ndarray,
        body_rates: np.ndarray,
        stamp: float | None = None,
        now: float | None = None,
    ) -> ControlOutput:
        """Rotor speeds for the state (world position/velocity, body-to-world R, body rates)
        measured at ``stamp`` (sim s; the disturbance rejection's clock, None: not updated),
        sent at ``now`` (the predictor's clock; None: not predicted).

        Non-finite input gives the hover command (the failsafe decides what to do next).
        """
        state = (position, velocity, rotation, body_rates, ref.position, ref.velocity,
                 ref.acceleration, ref.jerk)  # fmt: skip
        if not all(np.all(np.isfinite(v)) for v in state) or not math.isfinite(ref.yaw):
            return self.hover_output()
        g = self.params.gravity
        if self.motors is not None:
            self.motors.advance(stamp)
        predicting = self.predictor is not None and stamp is not None and now is not None
        correction = self._correction(ref, position, velocity, rotation, stamp, predicting)
        if predicting:
            ref, position, velocity, rotation, body_rates = self._predicted(
                ref, stamp, now, position, velocity, rotation, body_rates
            )
        acc = commanded_acceleration(ref, position, velocity, self.position_gains)
        if correction is not None:
            acc = acc + correction
        wanted = acc.copy()
        # Keep the desired tilt within max_tilt (the small-angle law of eq. 12 beyond it
        # would ask for more than the linearization can deliver).
        horizontal = math.hypot(acc[0], acc[1])
        limit = g * math.tan(self.max_tilt)
        if horizontal > limit:
            acc[:2] *= limit / horizontal
        acc[2] = min(max(acc[2], -self.max_descent), self.max_climb)
        roll_des, pitch_des = desired_roll_pitch(acc[0], acc[1], ref.yaw, g)
        tilted = max(abs(roll_des), abs(pitch_des)) > self.max_tilt
        roll_des = min(max(roll_des, -self.max_tilt), self.max_tilt)
        pitch_des = min(max(pitch_des, -self.max_tilt), self.max_tilt)

        roll, pitch, yaw = euler_zxy(rotation)
        p, q, r = body_rates
        kp, kd = self.attitude_gains.kp, self.attitude_gains.kd
        # Eq. 10's p_des, q_des: eq. 12 differentiated along the reference (its jerk), so
        # the attitude loop leads instead of lagging the reference's tilt (about hover the
        # body rates are the Euler rates). Zero on a hold.
        p_des, q_des = 0.0, 0.0
        if self.rate_feedforward:
            p_des, q_des = desired_roll_pitch(ref.jerk[0], ref.jerk[1], ref.yaw, g)
        dw_phi = kp[0] * (roll_des - roll) + kd[0] * (p_des - p)
        dw_theta = kp[1] * (pitch_des - pitch) + kd[1] * (q_des - q)
        if self.motors is not None:
            dw_phi, dw_theta = self._motor_feedback(dw_phi, dw_theta)
        dw_psi = kp[2] * wrap_angle(ref.yaw - yaw) + kd[2] * (0.0 - r)
        vertical = acc[2]
        if self.tilt_compensation:
            # Thrust along z_B: its vertical part is cos(phi) cos(theta) of it (R[2, 2]).
            tilt = max(rotation[2, 2], math.cos(2.0 * self.max_tilt))
            vertical = (g + acc[2]) / tilt - g
        dw_f = self._dw_f_per_acc * vertical  # eq. 10
        deviations = np.array([dw_f, dw_phi, dw_theta, dw_psi])
        wrench = self.mixer.wrench_from_deviations(deviations)
        speeds = self.mixer.speeds_from_wrench(wrench)
        if not np.all(np.isfinite(speeds)):
            return self.hover_output()
        self._sent(speeds, now, correction, wanted, acc, horizontal > limit or tilted)
        if correction is None:
            return ControlOutput(speeds, acc, roll_des, pitch_des, deviations, wrench)
        return ControlOutput(speeds, acc, roll_des, pitch_des, deviations, wrench, correction)

    def _sent(
        self,
        speeds: np.ndarray,
        now: float | None,
        correction: np.ndarray | None,
        wanted: np.ndarray,
        acc: np.ndarray,
        cut: bool,
    ) -> None:
        """The command sent, to the models that keep it: the motors', the predictor's and
        the disturbance rejection's (its thrust and, per axis, the side the command
        ``wanted`` was saturated on: ``cut`` horizontally, ``acc`` what was left)."""
        if self.motors is not None:
            self.motors.command = speeds.copy()
        if self.predictor is not None and now is not None:
            self.predictor.sent(now, speeds)
        if correction is None:
            return
        saturated = np.zeros(3)
        if cut:
            saturated[:2] = np.sign(wanted[:2])
        if acc[2] != wanted[2]:
            saturated[2] = np.sign(wanted[2])
        thrust = self.params.thrust_coefficient * float(np.sum(speeds * speeds))
        self.disturbance.applied(thrust, saturated)
