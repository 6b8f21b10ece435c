"""The gust gain set (beyond the paper): the attitude loop with the motors' lag fed back
places its third pole where it is asked, the paper's loop is unchanged without it, a
vehicle holding a point in a 6 m/s wind with moderate gusts, 3 cm of position noise and
20 ms of delay stays within the RMSE docs/controller.md claims, and the gain sets and the
scenario's ``controller.gains`` key choose the node's parameters."""

import math

import numpy as np
import pytest

from apf_world.flight_settings import GUST_GAINS, PAPER_GAINS
from apf_world.odometry import OdometrySettings
from apf_world.scenario import ScenarioError, parse_scenario
from quad_controller.control import (
    NestedPDController,
    PositionGains,
    attitude_closed_loop_poles,
    attitude_gains_from_poles,
)
from quad_controller.disturbance import DisturbanceSettings
from quad_controller.flight import FlightController
from quad_controller.gain_sets import (
    FROM_SCENARIO,
    GAIN_SETS,
    attitude_gains,
    position_gains,
    with_gain_set,
)
from quad_controller.lockstep import LockstepSettings, LockstepSystem, LockstepVehicle
from quad_controller.trajectory import ReferencePoint
from quad_model.vehicle import VehicleParams
from quad_sim.aerodynamics import vehicle_dynamics
from quad_sim.dynamics import QuadState
from quad_sim.gusts import gusty_wind
from quad_sim.odometry_sensor import OdometrySensor
from quad_sim.simulation import Simulation

PARAMS = VehicleParams()
GUST = GAIN_SETS[GUST_GAINS]
HOLD = np.array([0.0, 0.0, 1.0])
RAW = {'name': 'gusty', 'field': {'size': [14, 6]}, 'start': [1, 1], 'goal': [12, 4]}


def gust_controller(params: VehicleParams = PARAMS, **overrides) -> NestedPDController:
    """The gust set's core with the observer, as the node builds it."""
    p = {**GUST, 'attitude_damping': 0.7, 'yaw_bandwidth': 3.0, **overrides}
    rejection = DisturbanceSettings(
        'observer', observer_bandwidth=p['disturbance_observer_bandwidth'],
        limit=p['disturbance_limit'],
    )  # fmt: skip
    return NestedPDController(
        params, position_gains(p), attitude_gains(params, p), p['max_tilt'],
        disturbance=rejection,
    )  # fmt: skip


@pytest.mark.parametrize('pole', [6.0, 20.0, 30.0])
def test_the_motor_feedback_places_the_third_pole(pole):
    gains = attitude_gains_from_poles(PARAMS, 20.0, 0.7, motor_pole=pole)
    roll = np.sort_complex(attitude_closed_loop_poles(PARAMS, gains)[0])
    wanted = np.sort_complex(np.roots(np.polymul([1.0, 28.0, 400.0], [1.0, pole])))
    assert np.allclose(roll, wanted, atol=1e-6)
    assert gains.motor[0] == pytest.approx((28.0 + pole) / PARAMS.motor_gain - 1.0)
    assert gains.motor[2] == 0.0  # yaw keeps the paper's loop


def test_without_the_motor_feedback_the_gains_are_the_papers():
    plain = attitude_gains_from_poles(PARAMS)
    assert plain.motor == (0.0, 0.0, 0.0)
    assert NestedPDController(PARAMS).motors is None
    # The pair at 20 rad/s is out of reach without it: the third pole would be negative.
    with pytest.raises(ValueError, match='motor_gain'):
        attitude_gains_from_poles(PARAMS, 20.0, 0.7)


def test_the_motor_model_follows_the_commands_lag():
    """The modelled rotors close e^(-km dt) of the gap to the command each step."""
    core = gust_controller()
    ref = ReferencePoint.hold(0.0, HOLD + np.array([0.5, 0.0, 0.0]), 0.0)
    state = QuadState.hover(HOLD, PARAMS)
    args = (state.position, state.velocity, state.rotation, state.body_rates)
    first = core.compute(ref, *args, stamp=0.0).rotor_speeds
    before = core.motors.speeds.copy()
    core.compute(ref, *args, stamp=0.02)
    decay = math.exp(-PARAMS.motor_gain * 0.02)
    assert np.allclose(core.motors.speeds, first + (before - first) * decay)
    core.compute(ref, *args, stamp=1.0)  # a gap: the model starts again at hover
    assert np.allclose(core.motors.speeds, PARAMS.hover_rotor_speed)


def hold_in_gusts(core: NestedPDController, seconds: float = 30.0, seed: int = 7) -> np.ndarray:
    """The true position error holding HOLD in 6 m/s with moderate gusts (full from the
    start), 3 cm / 5 cm/s / 0.01 rad of noise and 20 ms of delay, after 10 s to settle,
    against the truth at each answered odometry's stamp."""
    wind = (6.0, 0.0, 0.0)
    gusts = gusty_wind('moderate', seed, HOLD[2], wind, 0.001)
    sim = Simulation(vehicle_dynamics(PARAMS, True, wind), None,
                     QuadState.hover(HOLD, PARAMS), 0.001, gusts=gusts)  # fmt: skip
    odometry = OdometrySettings(position_noise=0.03, velocity_noise=0.05,
                                attitude_noise=0.01, delay=0.02, seed=seed)  # fmt: skip
    flight = FlightController(PARAMS, controller=core)
    vehicle = LockstepVehicle('uav', flight, sim, sensor=OdometrySensor(odometry, 0.02))
    system = LockstepSystem([vehicle], LockstepSettings(control_period=0.02, physics_step=0.001))
    truth, errors = {}, []
    for k in range(round((10.0 + seconds) / 0.02)):
        record = system.step()[0]
        truth[k] = record.state.position.copy()
        if k >= 500 and record.odometry_stamp is not None:
            errors.append(truth[round(record.odometry_stamp / 0.02)] - HOLD)
    return np.array(errors)


def test_the_gust_set_holds_a_point_in_gusts_within_its_rmse():
    """docs/controller.md ('Flying in gusts'): within the target's 0.10 m of RMSE holding
    in the target air (measured 0.083 m over these 30 s, the wind full from the start);
    the stiff observer of the realism bench (kp 4, kd 3, attitude poles at 10 rad/s
    without the motor feedback) more than twice that in the same air."""
    errors = hold_in_gusts(gust_controller())
    rmse = float(np.sqrt(np.mean(np.sum(errors**2, axis=1))))
    assert rmse <= 0.10
    stiff = NestedPDController(
        PARAMS, PositionGains((4.0,) * 3, (3.0,) * 3), attitude_gains_from_poles(PARAMS, 10.0),
        0.6, disturbance=DisturbanceSettings('observer'),
    )  # fmt: skip
    slow = hold_in_gusts(stiff)
    assert float(np.sqrt(np.mean(np.sum(slow**2, axis=1)))) > 2.0 * rmse


def test_the_gain_sets_choose_the_node_parameters():
    given = {'gains': PAPER_GAINS, 'position_kp_xy': 2.5, 'max_tilt': 0.3}
    assert with_gain_set(given, None) == given  # paper: as given
    gust = with_gain_set({**given, 'gains': GUST_GAINS}, None)
    assert gust['position_kp_xy'] == GUST['position_kp_xy'] and gust['max_tilt'] == 0.8
    scenario = parse_scenario({**RAW, 'controller': {'gains': 'gust'}})
    assert with_gain_set({**given, 'gains': FROM_SCENARIO}, scenario)['max_tilt'] == 0.8
    assert with_gain_set({**given, 'gains': FROM_SCENARIO}, None) == {
        **given, 'gains': FROM_SCENARIO
    }  # fmt: skip
    assert parse_scenario(RAW).controller.gains == PAPER_GAINS


@pytest.mark.parametrize('value', ['stiff', 1, None, ['gust']])
def test_an_unknown_gain_set_is_refused_in_one_line(value):
    with pytest.raises(ScenarioError, match=r'^controller\.gains: expected one of paper, gust'):
        parse_scenario({**RAW, 'controller': {'gains': value}})


@pytest.mark.parametrize('rejection', ['none', 'observer'])
def test_the_reactive_layer_is_told_the_push_the_observer_has_estimated(rejection):
    """The layer predicts the vehicle's motion from its acceleration: the thrust's at the
    attitude flown, and with the observer the disturbance it has estimated (a vehicle
    tilted into a wind holds still; without the estimate the layer would see it
    accelerating upwind)."""
    from quad_controller.reactive import EvasionSettings

    core = NestedPDController(PARAMS, disturbance=DisturbanceSettings(rejection))
    evasion = EvasionSettings.for_scenario(parse_scenario(RAW), 0.37, 1.0)
    flight = FlightController(PARAMS, controller=core, evasion=evasion)
    seen = []
    react = flight._react

    def spy(ref, stamp, position, velocity, accel):
        seen.append(np.array(accel))
        return react(ref, stamp, position, velocity, accel)

    flight._react = spy
    tilt = 0.2  # rad of pitch: the thrust pushes along +x at g tan(0.2)
    c, s = math.cos(tilt), math.sin(tilt)
    rotation = np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])
    core.disturbance.estimate[:] = [-1.98, 0.3, 0.0]  # a wind's drag along -x
    flight.on_odometry(0.0, 0.0, HOLD, np.zeros(3), rotation, np.zeros(3))
    thrust = PARAMS.gravity * math.tan(tilt)
    expected = [thrust - 1.98, 0.3] if rejection == 'observer' else [thrust, 0.0]
    assert np.allclose(seen[0], expected)
