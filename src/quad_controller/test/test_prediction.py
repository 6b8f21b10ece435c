"""The odometry predicted over its age (beyond the paper): the predictor carries a state
with the rotor speeds commanded meanwhile as the simulator does, the reference is carried
as far, the paper's loops keep no predictor, and a seeded hover on odometry 60 ms late
that diverges with the gust set's loops alone holds with the prediction."""

import math

import numpy as np
import pytest

from apf_world.odometry import OdometrySettings
from quad_controller.control import NestedPDController
from quad_controller.flight import FlightController
from quad_controller.gain_sets import GAIN_SETS, nested_controller
from quad_controller.lockstep import LockstepSettings, LockstepSystem, LockstepVehicle
from quad_controller.prediction import HISTORY, StatePredictor, reference_ahead
from quad_controller.trajectory import ReferencePoint, TrajectoryLimits
from quad_model.rotation import rotation_matrix_zxy
from quad_model.vehicle import VehicleParams
from quad_sim.aerodynamics import vehicle_dynamics
from quad_sim.dynamics import QuadState
from quad_sim.odometry_sensor import OdometrySensor
from quad_sim.simulation import Simulation

PARAMS = VehicleParams()
HOLD = np.array([0.0, 0.0, 1.0])
PERIOD = 0.02  # s


def test_the_prediction_follows_the_simulator_over_the_commands_sent():
    """From a tilted, turning, moving state, 60 ms of varied commands: the predictor's
    state at the end against the simulator's (1 ms RK4, first-order motors)."""
    start = QuadState.hover((0.0, 0.0, 1.0), PARAMS)
    start.velocity = np.array([0.5, -0.3, 0.1])
    start.rotation = rotation_matrix_zxy(0.1, -0.05, 0.3)
    start.body_rates = np.array([0.4, -0.2, 0.1])
    sim = Simulation(vehicle_dynamics(PARAMS, False, (0.0, 0.0, 0.0)), None, start, 0.001)
    predictor = StatePredictor(PARAMS, 0.1)
    w_h = PARAMS.hover_rotor_speed
    # The rotors at the hover speed until t = 0 (the simulator starts there).
    predictor.sent(-0.1, np.full(4, w_h))
    first = sim.state
    begin = (first.position.copy(), first.velocity.copy(), first.rotation.copy(),
             first.body_rates.copy())  # fmt: skip
    for k, delta in enumerate(([30, -20, 10, 0], [-10, 25, 0, 15], [5, 5, -30, 20])):
        command = w_h + np.array(delta, dtype=float)
        predictor.sent(k * PERIOD, command)
        sim.command = command
        sim.advance(round(PERIOD / 0.001))
    end = sim.state
    position, velocity, rotation, rates = predictor.predict(0.0, 3 * PERIOD, *begin, np.zeros(3))
    off = [np.linalg.norm(a - b) for a, b in zip(
        (position, velocity, rotation, rates),
        (end.position, end.velocity, end.rotation, end.body_rates), strict=True)]  # fmt: skip
    assert off[0] < 1e-4 and off[1] < 1e-3 and off[2] < 1e-3 and off[3] < 0.01, off
    # Without the commands (the hover speed held) the rates are off by far more.
    held = StatePredictor(PARAMS, 0.1).predict(0.0, 3 * PERIOD, *begin, np.zeros(3))
    assert np.linalg.norm(held[3] - end.body_rates) > 10.0 * off[3]


def test_no_age_or_a_horizon_caps_the_prediction():
    predictor = StatePredictor(PARAMS, 0.05)
    state = (np.zeros(3), np.array([1.0, 0.0, 0.0]), np.eye(3), np.zeros(3))
    same = predictor.predict(1.0, 1.0, *state, np.zeros(3))
    assert all(a is b for a, b in zip(same, state, strict=True))
    # At the hover speed with no disturbance: moving on at its velocity, 0.05 s at most.
    position = predictor.predict(0.0, 0.08, *state, np.zeros(3))[0]
    assert position == pytest.approx([0.05, 0.0, 0.0], abs=1e-6)
    with pytest.raises(ValueError, match='odometry_prediction'):
        StatePredictor(PARAMS, HISTORY + 0.01)


def test_the_reference_is_carried_along_its_derivatives():
    ref = ReferencePoint(2.0, np.array([1.0, 2.0, 1.0]), np.array([0.5, 0.0, 0.0]),
                         np.array([0.0, 0.2, 0.0]), 0.3, np.array([0.0, 0.0, 1.0]))  # fmt: skip
    ahead = reference_ahead(ref, 0.1)
    assert ahead.time == pytest.approx(2.1) and ahead.yaw == 0.3
    assert ahead.position == pytest.approx([1.05, 2.001, 1.0 + 0.001 / 6.0])
    assert ahead.velocity == pytest.approx([0.5, 0.02, 0.005])
    assert ahead.acceleration == pytest.approx([0.0, 0.2, 0.1])


def test_the_paper_s_loops_keep_no_predictor_and_the_gust_set_one():
    assert NestedPDController(PARAMS).predictor is None
    assert GAIN_SETS['gust']['odometry_prediction'] == 0.1


def hover(prediction: float, delay: float = 0.06, seconds: float = 6.0) -> float:
    """The largest error (m; inf: more than 1 m off) holding (0, 0, 1) in still air with
    the gust set's loops, on 3 cm of noise ``delay`` late (seed 7)."""
    parameters = {**GAIN_SETS['gust'], 'odometry_prediction': prediction,
                  'attitude_damping': 0.7, 'yaw_bandwidth': 3.0,
                  'disturbance_rejection': 'observer',
                  'disturbance_integral_gain': 0.3}  # fmt: skip
    core = nested_controller(PARAMS, parameters, None)
    flight = FlightController(PARAMS, TrajectoryLimits(), core)
    sim = Simulation(
        vehicle_dynamics(PARAMS, False, (0.0, 0.0, 0.0)), None, QuadState.hover(HOLD, PARAMS),
        0.001,
    )  # fmt: skip
    sensor = OdometrySensor(
        OdometrySettings(position_noise=0.03, velocity_noise=0.05, attitude_noise=0.01,
                         delay=delay, seed=7), PERIOD,
    )  # fmt: skip
    system = LockstepSystem([LockstepVehicle('vehicle', flight, sim, sensor=sensor)],
                            LockstepSettings(PERIOD, 0.001))  # fmt: skip
    worst = 0.0
    for _ in range(round(seconds / PERIOD)):
        error = float(np.linalg.norm(system.step()[0].state.position - HOLD))
        if not math.isfinite(error) or error > 1.0:
            return math.inf
        worst = max(worst, error)
    return worst


def test_a_hover_60_ms_late_diverges_without_the_prediction_and_holds_with_it():
    assert math.isinf(hover(0.0))
    assert hover(0.1) < 0.06  # measured 0.05 m over 15 s (bench_gust_lag.py)
