"""The rigid body and motors (eqs. 2, 4-8): hover, free fall, r x F moments, conservation, RK4."""

import math
from dataclasses import replace

import numpy as np
import pytest

from quad_model.rotation import rotation_matrix_zxy
from quad_model.vehicle import VehicleParams, VehicleParamsError
from quad_sim.dynamics import STATE_SIZE, QuadrotorDynamics, QuadState

PARAMS = VehicleParams()
DT = 0.001


def _fly(dynamics, state, cmd, seconds, dt=DT):
    return dynamics.step(state, cmd, dt, steps=round(seconds / dt))


def test_hover_holds_position_for_10_s():
    dynamics = QuadrotorDynamics(PARAMS)
    start = QuadState.hover([2.0, 3.0, 1.0], PARAMS, yaw=0.7)
    end = _fly(dynamics, start, [PARAMS.hover_rotor_speed] * 4, 10.0)
    assert np.linalg.norm(end.position - start.position) < 1e-6
    assert np.linalg.norm(end.velocity) < 1e-6
    np.testing.assert_allclose(end.rotation, start.rotation, atol=1e-9)


def test_hover_speed_is_eq8():
    thrust, moments = QuadrotorDynamics(PARAMS).rotor_wrench([PARAMS.hover_rotor_speed] * 4)
    assert thrust == pytest.approx(PARAMS.mass * PARAMS.gravity, rel=1e-12)
    np.testing.assert_allclose(moments, 0.0, atol=1e-12)


def test_free_fall_with_motors_off_follows_g_t2_over_2():
    dynamics = QuadrotorDynamics(PARAMS)
    start = QuadState(position=[0.0, 0.0, 50.0])  # rotors at rest
    for t in (0.5, 1.0, 2.0):
        end = _fly(dynamics, start, [0.0] * 4, t)
        assert end.position[2] == pytest.approx(50.0 - 0.5 * PARAMS.gravity * t * t, abs=1e-9)
        assert end.velocity[2] == pytest.approx(-PARAMS.gravity * t, abs=1e-9)
        np.testing.assert_allclose(end.position[:2], 0.0, atol=1e-12)


def test_motors_are_first_order_and_clipped():
    dynamics = QuadrotorDynamics(PARAMS)
    start = QuadState(position=[0.0, 0.0, 100.0])
    cmd = [400.0, 600.0, 2 * PARAMS.rotor_speed_max, -50.0]
    end = _fly(dynamics, start, cmd, 0.1)
    decay = 1.0 - math.exp(-PARAMS.motor_gain * 0.1)
    expected = np.array([400.0, 600.0, PARAMS.rotor_speed_max, 0.0]) * decay
    np.testing.assert_allclose(end.rotor_speeds, expected, rtol=1e-9)
    long = _fly(dynamics, start, cmd, 3.0)
    assert long.rotor_speeds.max() <= PARAMS.rotor_speed_max
    assert long.rotor_speeds.min() >= PARAMS.rotor_speed_min


ROTOR_POSITIONS = PARAMS.arm_length * np.array(
    [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]]
)


@pytest.mark.parametrize(
    'speeds', [[500.0, 700.0, 450.0, 300.0], [800.0, 200.0, 600.0, 650.0], [0.0, 0.0, 900.0, 0.0]]
)
def test_roll_and_pitch_moments_are_r_cross_f(speeds):
    thrust, moments = QuadrotorDynamics(PARAMS).rotor_wrench(speeds)
    forces = [np.array([0.0, 0.0, PARAMS.thrust_coefficient * w * w]) for w in speeds]
    expected = sum(np.cross(r, f) for r, f in zip(ROTOR_POSITIONS, forces, strict=True))
    np.testing.assert_allclose(moments[:2], expected[:2], rtol=1e-12, atol=1e-15)
    assert thrust == pytest.approx(sum(f[2] for f in forces))


def _differential(rotor_up, rotor_down, fraction=0.05):
    # Change w^2 (thrust and rotor moment) by the same amount up and down, so that the
    # total thrust and the other two moments stay as they were.
    w2 = np.full(4, PARAMS.hover_rotor_speed**2)
    for k in rotor_up:
        w2[k - 1] *= 1.0 + fraction
    for k in rotor_down:
        w2[k - 1] *= 1.0 - fraction
    return np.sqrt(w2)


def _response(cmd, seconds=0.3):
    dynamics = QuadrotorDynamics(PARAMS)
    start = QuadState.hover([0.0, 0.0, 10.0], PARAMS)
    start.rotor_speeds = np.asarray(cmd, dtype=float)
    return _fly(dynamics, start, cmd, seconds)


def test_rotor_2_up_rotor_4_down_rolls_positive_and_drifts_to_minus_y():
    end = _response(_differential([2], [4]))
    roll, pitch, yaw = end.euler
    assert roll > 0.05 and end.body_rates[0] > 0.0
    assert abs(pitch) < 1e-9 and abs(yaw) < 1e-9
    # Positive roll tilts z_B towards -y (eq. 1, third column).
    assert end.velocity[1] < 0.0


def test_rotor_3_up_rotor_1_down_pitches_positive_and_drifts_to_plus_x():
    end = _response(_differential([3], [1]))
    roll, pitch, yaw = end.euler
    assert pitch > 0.05 and end.body_rates[1] > 0.0
    assert abs(roll) < 1e-9 and abs(yaw) < 1e-9
    assert end.velocity[0] > 0.0


def test_rotors_1_and_3_up_yaw_positive():
    # M1 and M3 act along +z_B (the paper's text), so M_z = M1 - M2 + M3 - M4.
    end = _response(_differential([1, 3], [2, 4]))
    roll, pitch, yaw = end.euler
    assert yaw > 0.01 and end.body_rates[2] > 0.0
    assert abs(roll) < 1e-9 and abs(pitch) < 1e-9
    np.testing.assert_allclose(end.position[:2], 0.0, atol=1e-9)


TUMBLE_PARAMS = replace(PARAMS, inertia=(0.010, 0.018, 0.024))


def _tumbling_start():
    return QuadState(
        position=[0.0, 0.0, 0.0],
        velocity=[0.3, -0.2, 0.1],
        rotation=rotation_matrix_zxy(0.2, -0.4, 1.0),
        body_rates=[2.0, -3.0, 1.5],
    )


def test_torque_free_tumbling_without_gravity_conserves_angular_momentum_and_energy():
    dynamics = QuadrotorDynamics(TUMBLE_PARAMS, gravity=0.0)
    inertia = np.diag(TUMBLE_PARAMS.inertia)
    state = _tumbling_start()
    momentum0 = state.rotation @ inertia @ state.body_rates
    energy0 = 0.5 * state.body_rates @ inertia @ state.body_rates
    for _ in range(5):
        state = _fly(dynamics, state, [0.0] * 4, 1.0)
        momentum = state.rotation @ inertia @ state.body_rates
        energy = 0.5 * state.body_rates @ inertia @ state.body_rates
        assert np.linalg.norm(momentum - momentum0) < 1e-8 * np.linalg.norm(momentum0)
        assert energy == pytest.approx(energy0, rel=1e-8)
    # It really tumbles (the body rates change), and the centre moves in a straight line.
    assert np.linalg.norm(state.body_rates - [2.0, -3.0, 1.5]) > 0.5
    np.testing.assert_allclose(state.position, [1.5, -1.0, 0.5], atol=1e-12)
    np.testing.assert_allclose(state.rotation @ state.rotation.T, np.eye(3), atol=1e-12)


def test_rk4_error_falls_about_16_fold_when_the_step_halves():
    dynamics = QuadrotorDynamics(TUMBLE_PARAMS)
    start = _tumbling_start()
    start.rotor_speeds = np.array([300.0, 350.0, 320.0, 280.0])
    cmd = [420.0, 380.0, 300.0, 410.0]
    seconds = 0.4
    reference = np.array(dynamics.step_vector(start.to_vector(), cmd, 0.00025, 1600))
    errors = []
    for dt in (0.016, 0.008, 0.004):
        got = np.array(dynamics.step_vector(start.to_vector(), cmd, dt, round(seconds / dt)))
        errors.append(np.linalg.norm(got - reference))
    ratios = [errors[0] / errors[1], errors[1] / errors[2]]
    for ratio in ratios:
        assert 12.0 < ratio < 20.0, (errors, ratios)


def test_state_vector_round_trip():
    state = _tumbling_start()
    state.rotor_speeds = np.array([1.0, 2.0, 3.0, 4.0])
    vector = state.to_vector()
    assert len(vector) == STATE_SIZE
    back = QuadState.from_vector(vector)
    for name in ('position', 'velocity', 'rotation', 'body_rates', 'rotor_speeds'):
        np.testing.assert_allclose(getattr(back, name), getattr(state, name), atol=1e-15)
    np.testing.assert_allclose(back.body_velocity, state.rotation.T @ state.velocity)


def test_step_does_not_modify_its_input():
    dynamics = QuadrotorDynamics(PARAMS)
    state = QuadState.hover([0.0, 0.0, 1.0], PARAMS)
    before = state.to_vector()
    dynamics.step(state, [0.0] * 4, DT, steps=10)
    assert state.to_vector() == before


@pytest.mark.parametrize(
    ('change', 'key'),
    [
        ({'mass': -1.0}, 'mass'),
        ({'inertia': (0.01, 0.01, 0.05)}, 'inertia'),
        ({'inertia': (0.01, 0.0, 0.01)}, 'inertia'),
    ],
)
def test_invalid_parameters_are_refused(change, key):
    with pytest.raises(VehicleParamsError, match=key):
        QuadrotorDynamics(replace(PARAMS, **change))


def test_unrolled_rk4_matches_the_textbook_rk4():
    dynamics = QuadrotorDynamics(TUMBLE_PARAMS)
    start = _tumbling_start()
    start.rotor_speeds = np.array([300.0, 1600.0, 320.0, -5.0])  # outside the limits
    # Commands beyond both limits exercise the clipping too.
    cmd = dynamics.clip_command([420.0, 3000.0, 300.0, -10.0])
    fast = slow = start.to_vector()
    for _ in range(500):
        fast = dynamics.rk4_step(fast, cmd, DT)
        slow = dynamics.rk4_step_reference(slow, cmd, DT)
    np.testing.assert_allclose(fast, slow, rtol=1e-12, atol=1e-12)
    assert fast[14] == PARAMS.rotor_speed_max and fast[16] == 0.0


def test_the_dynamics_follow_the_rotor_geometry_of_the_parameters():
    """An 'x' layout (rotors between the axes): rotors 1 and 2 (the front pair) up and 3
    and 4 down balance about x, where a '+' vehicle (rotor 2 up, 4 down) rolls."""
    d = PARAMS.arm_length / math.sqrt(2.0)
    x_layout = replace(PARAMS, rotor_positions=((d, -d), (d, d), (-d, d), (-d, -d)))
    w = PARAMS.hover_rotor_speed
    speeds = [w * 1.05, w * 1.05, w * 0.95, w * 0.95]
    start = QuadState.hover([0.0, 0.0, 5.0], PARAMS)
    start.rotor_speeds = np.array(speeds)
    x_end = QuadrotorDynamics(x_layout).step(start, speeds, DT, steps=100)
    plus_end = QuadrotorDynamics(PARAMS).step(start, speeds, DT, steps=100)
    assert plus_end.body_rates[0] > 0.1  # Mx = L (F2 - F4) > 0
    assert abs(x_end.body_rates[0]) < 1e-9  # Mx = kF sum y_k w_k^2 = 0
    assert x_end.body_rates[1] < -0.1  # My = -kF sum x_k w_k^2 < 0


def test_the_plus_layout_closure_and_the_general_one_agree():
    dynamics = QuadrotorDynamics(PARAMS)
    assert PARAMS.is_plus_layout
    plus, general = dynamics._make_rates(plus=True), dynamics._make_rates(plus=False)
    rng = np.random.default_rng(7)
    for _ in range(50):
        args = rng.normal(size=15)
        args[7:] = rng.uniform(0.0, 1500.0, size=8)
        np.testing.assert_allclose(plus(*args), general(*args), rtol=1e-12, atol=1e-9)
    d = PARAMS.arm_length / math.sqrt(2.0)
    assert not replace(PARAMS, rotor_positions=((d, -d), (d, d), (-d, d), (-d, -d))).is_plus_layout
