"""Control laws and mixer: eq. 12 against eq. 1, the mixer against the sim's r x F model,
the attitude poles, saturation."""

import math

import numpy as np
import pytest

from quad_controller.control import (
    Mixer,
    NestedPDController,
    attitude_closed_loop_poles,
    attitude_gains_from_poles,
    commanded_acceleration,
    desired_roll_pitch,
)
from quad_controller.trajectory import ReferencePoint
from quad_model.rotation import rotation_matrix_zxy
from quad_model.vehicle import VehicleParams
from quad_sim.dynamics import QuadrotorDynamics

PARAMS = VehicleParams()
DYN = QuadrotorDynamics(PARAMS)
MG = PARAMS.mass * PARAMS.gravity


@pytest.mark.parametrize('yaw', [0.0, 0.4, -1.3, 2.9])
def test_eq12_inverts_the_linearized_eq1(yaw):
    """The thrust direction R e_z of eq. 1 at (phi_des, theta_des) gives the accelerations."""
    g = PARAMS.gravity
    acc = np.array([0.05, -0.03])  # small: eq. 12 is a small-angle law
    roll, pitch = desired_roll_pitch(acc[0], acc[1], yaw, g)
    thrust_dir = rotation_matrix_zxy(roll, pitch, yaw)[:, 2]
    np.testing.assert_allclose(g * thrust_dir[:2] / thrust_dir[2], acc, rtol=2e-3)
    # The printed theta_des (minus before the y term) fails this for a non-zero yaw.
    printed_pitch = (acc[0] * math.cos(yaw) - acc[1] * math.sin(yaw)) / g
    if abs(math.sin(yaw)) > 0.1:
        thrust_dir = rotation_matrix_zxy(roll, printed_pitch, yaw)[:, 2]
        assert not np.allclose(g * thrust_dir[:2] / thrust_dir[2], acc, rtol=0.05)


def test_eq11_pd_law():
    ref = ReferencePoint(0.0, np.array([1.0, 2.0, 3.0]), np.array([0.5, 0, 0]),
                         np.array([0, 0.2, 0]), 0.0)  # fmt: skip
    acc = commanded_acceleration(ref, np.zeros(3), np.zeros(3), NestedPDController(PARAMS)
                                 .position_gains)  # fmt: skip
    np.testing.assert_allclose(acc, [1.0 + 0.5, 2.0 + 0.2, 3.0])


def test_hover_command_is_exactly_mg_and_no_moment():
    mixer = Mixer(PARAMS)
    speeds = mixer.speeds(np.zeros(4))
    np.testing.assert_allclose(speeds, PARAMS.hover_rotor_speed, rtol=1e-12)
    thrust, moments = DYN.rotor_wrench(speeds)
    assert thrust == pytest.approx(MG, rel=1e-12)
    np.testing.assert_allclose(moments, 0.0, atol=1e-12)
    # And the whole controller at the reference, level, at rest.
    ctl = NestedPDController(PARAMS)
    ref = ReferencePoint.hold(0.0, [1.0, 2.0, 1.0], 0.3)
    out = ctl.compute(ref, np.array([1.0, 2.0, 1.0]), np.zeros(3),
                      rotation_matrix_zxy(0, 0, 0.3), np.zeros(3))  # fmt: skip
    thrust, moments = DYN.rotor_wrench(out.rotor_speeds)
    assert thrust == pytest.approx(MG, rel=1e-12)
    np.testing.assert_allclose(moments, 0.0, atol=1e-12)


@pytest.mark.parametrize('axis', [1, 2, 3])
@pytest.mark.parametrize('sign', [1.0, -1.0])
def test_each_deviation_gives_its_moment_exactly(axis, sign):
    """dw_phi -> +Mx, dw_theta -> +My, dw_psi -> +Mz by r x F in the sim's model; nothing
    else changes (no cross-coupling, thrust kept)."""
    mixer = Mixer(PARAMS)
    deviations = np.zeros(4)
    deviations[axis] = sign * 20.0
    speeds = mixer.speeds(deviations)
    thrust, moments = DYN.rotor_wrench(speeds)
    wanted = mixer.wrench_from_deviations(deviations)
    assert thrust == pytest.approx(MG, rel=1e-12)
    np.testing.assert_allclose(moments, wanted[1:], atol=1e-12)
    assert np.sign(moments[axis - 1]) == sign
    # Eq. 9 as printed gives the same to first order (same signs, same slope).
    _lin_thrust, lin_moments = DYN.rotor_wrench(mixer.speeds_linear(deviations))
    assert np.sign(lin_moments[axis - 1]) == sign
    assert lin_moments[axis - 1] == pytest.approx(moments[axis - 1], rel=0.05)


def test_thrust_deviation_matches_eq10():
    mixer = Mixer(PARAMS)
    acc_z = 1.5
    dw_f = PARAMS.mass / (8 * PARAMS.thrust_coefficient * PARAMS.hover_rotor_speed) * acc_z
    thrust, moments = DYN.rotor_wrench(mixer.speeds(np.array([dw_f, 0, 0, 0])))
    assert thrust == pytest.approx(PARAMS.mass * (PARAMS.gravity + acc_z), rel=1e-12)
    np.testing.assert_allclose(moments, 0.0, atol=1e-12)


def test_attitude_poles_are_placed_and_well_above_the_position_loop():
    gains = attitude_gains_from_poles(PARAMS, bandwidth=6.0, damping=0.7, yaw_bandwidth=3.0)
    poles = attitude_closed_loop_poles(PARAMS, gains)
    for axis, (wn, zeta) in enumerate([(6.0, 0.7), (6.0, 0.7), (3.0, 0.7)]):
        roots = poles[axis]
        assert np.all(roots.real < 0)
        pair = roots[np.abs(roots.imag) > 1e-9]
        np.testing.assert_allclose(np.abs(pair), wn, rtol=1e-9)
        np.testing.assert_allclose(-pair.real / np.abs(pair), zeta, rtol=1e-9)
        real = roots[np.abs(roots.imag) <= 1e-9]
        np.testing.assert_allclose(real, -(PARAMS.motor_gain - 2 * zeta * wn), rtol=1e-9)
    # Position loop of Table II: s^2 + s + 1, |poles| = 1 rad/s; roll/pitch 6x faster.
    assert np.abs(np.roots([1, 1, 1])).max() * 5 < np.abs(poles[0]).min()
    with pytest.raises(ValueError, match='motor_gain'):
        attitude_gains_from_poles(PARAMS, bandwidth=20.0, damping=0.7)


@pytest.mark.parametrize(
    'error',
    [np.array([1e6, 0, 0]), np.array([0, -1e6, 1e6]), np.array([0, 0, -1e9]),
     np.array([np.inf, 0, 0]), np.array([np.nan, 0, 0])],
)  # fmt: skip
def test_saturation_never_gives_nan(error):
    ctl = NestedPDController(PARAMS)
    ref = ReferencePoint.hold(0.0, np.array([0.0, 0.0, 1.0]) + error, 0.0)
    for rates in (np.zeros(3), np.array([50.0, -50.0, 30.0])):
        rotation = rotation_matrix_zxy(1.2, -0.9, 2.0)
        out = ctl.compute(ref, np.zeros(3), np.array([30.0, 0, -20]), rotation, rates)
        assert np.all(np.isfinite(out.rotor_speeds))
        assert np.all(out.rotor_speeds >= PARAMS.rotor_speed_min)
        assert np.all(out.rotor_speeds <= PARAMS.rotor_speed_max)
        assert abs(out.roll_des) <= ctl.max_tilt and abs(out.pitch_des) <= ctl.max_tilt


def test_saturated_mixer_keeps_the_moment_direction():
    mixer = Mixer(PARAMS)
    wrench = np.array([MG, 5.0, -2.5, 0.0])  # far beyond the available roll/pitch moment
    speeds = mixer.speeds_from_wrench(wrench)
    thrust, moments = DYN.rotor_wrench(speeds)
    assert thrust == pytest.approx(MG, rel=1e-9)
    assert moments[0] > 0 and moments[1] < 0
    assert moments[0] / moments[1] == pytest.approx(-2.0, rel=1e-9)
    assert (
        np.isclose(speeds, PARAMS.rotor_speed_max).any()
        or np.isclose(speeds, PARAMS.rotor_speed_min).any()
    )
