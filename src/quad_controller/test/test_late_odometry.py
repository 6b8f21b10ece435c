"""The gust set on late odometry (beyond the paper): the guard measures the odometry's lag
(its age plus the measurement period), hands the loops to the late-odometry gains once it
has been beyond the gust set's bound for its patience, and a vehicle holding a point on
odometry 60 ms late at 12.5 Hz, which the gust set alone diverges on, stays within 0.8 m
with the guard."""

import math

import numpy as np
import pytest

from apf_world.flight_settings import GUST_MAX_LAG
from apf_world.odometry import OdometrySettings
from quad_controller.flight import FlightController
from quad_controller.gain_sets import (
    GAIN_SETS,
    LATE_ODOMETRY_GAINS,
    late_odometry,
    nested_controller,
)
from quad_controller.late_odometry import PATIENCE, LateOdometry
from quad_controller.lockstep import LockstepSettings, LockstepSystem, LockstepVehicle
from quad_controller.trajectory import TrajectoryLimits
from quad_model.vehicle import VehicleParams
from quad_sim.aerodynamics import vehicle_dynamics
from quad_sim.dynamics import QuadState
from quad_sim.odometry_sensor import OdometrySensor
from quad_sim.simulation import Simulation

PARAMS = VehicleParams()
HOLD = np.array([0.0, 0.0, 1.0])
PERIOD = 0.02  # s, apf_mission's odometry period
# The node's parameters that are no gain set's (their defaults).
OTHER = {'attitude_damping': 0.7, 'yaw_bandwidth': 3.0, 'disturbance_rejection': 'observer',
         'disturbance_integral_gain': 0.3}  # fmt: skip


def node_parameters(gains: str) -> dict:
    return {**OTHER, **GAIN_SETS['gust'], 'gains': gains}


def guard() -> LateOdometry:
    late = late_odometry(PARAMS, node_parameters('gust'), None)
    assert late is not None
    return late


def test_only_the_gust_set_is_guarded_and_its_fallback_is_the_late_odometry_gains():
    assert late_odometry(PARAMS, {**node_parameters('paper')}, None) is None
    late = guard()
    fallback = late.fallback
    assert late.bound == GUST_MAX_LAG == 0.1
    assert fallback.position_gains.kp == (4.0, 4.0, 4.0) and fallback.max_tilt == 0.6
    assert fallback.motors is None  # the paper's attitude loop
    assert fallback.predictor is not None and fallback.predictor.horizon == 0.1
    settings = fallback.disturbance.settings
    assert settings.rejection == 'observer'
    assert settings.limit == LATE_ODOMETRY_GAINS['disturbance_limit'] == 3.0


def feed(late: LateOdometry, lags: list[float], period: float = PERIOD) -> list[int]:
    """Messages a period apart, each ``lag - period`` old on arrival: where it hands over."""
    due = []
    for k, lag in enumerate(lags):
        stamp = k * period
        if late.due(stamp + lag - period, stamp):
            due.append(k)
    return due


def test_odometry_within_the_bound_is_never_handed_over():
    late = guard()
    assert feed(late, [0.1] * 500) == [] and not late.engaged
    assert late.lag == pytest.approx(0.1)


def test_odometry_beyond_the_bound_is_handed_over_once_after_the_patience():
    late = guard()
    # 120 ms from message 10 on: the first late message is judged from 10, the patience
    # ends 0.1 s (5 periods) later.
    due = feed(late, [0.04] * 10 + [0.12] * 100)
    assert due == [10 + round(PATIENCE / PERIOD)] and late.engaged
    assert late.notice() == (
        'odometry 120 ms late (its age plus the measurement period) for 100 ms, beyond the '
        "gust gains' 100 ms: flying on with the late-odometry gains"
    )


def test_a_lost_message_now_and_then_is_no_hand_over():
    late = guard()
    # 80 ms late at 50 Hz, every fourth message lost: its successor is 20 ms later than
    # the bound.
    stamps = [k * PERIOD for k in range(400) if k % 4 != 3]
    assert not any(late.due(t + 0.08, t) for t in stamps)
    # A run of late messages shorter than the patience either.
    assert feed(guard(), ([0.04] * 10 + [0.12] * 4) * 20) == []


def test_a_gap_longer_than_the_failsafe_s_restarts_the_judgement():
    late = guard()
    assert feed(late, [0.12] * 4) == []
    assert not late.due(10.0 + 0.04, 10.0)  # after a gap: nothing to judge yet
    assert late._late_since is None


def hold(delay: float, rate: float, guarded: bool, seconds: float = 6.0):
    """A hold of (0, 0, 1) in still air on 3 cm of noise ``delay`` late, measured at
    ``rate`` (the bench's sensor): the largest error (inf: more than 1 m off), the flight
    controller and its warnings."""
    params = PARAMS
    gust = nested_controller(params, node_parameters('gust'), None)
    late = guard() if guarded else None
    flight = FlightController(params, TrajectoryLimits(), gust, late=late)
    sim = Simulation(
        vehicle_dynamics(params, False, (0.0, 0.0, 0.0)), None, QuadState.hover(HOLD, params),
        0.001,
    )  # fmt: skip
    sensor = OdometrySensor(
        OdometrySettings(position_noise=0.03, velocity_noise=0.05, attitude_noise=0.01,
                         delay=delay, rate=rate, seed=7), PERIOD,
    )  # fmt: skip
    vehicle = LockstepVehicle('vehicle', flight, sim, sensor=sensor)
    system = LockstepSystem([vehicle], LockstepSettings(PERIOD, 0.001))
    worst, notices = 0.0, []
    for _ in range(round(seconds / PERIOD)):
        record = system.step()[0]
        error = float(np.linalg.norm(record.state.position - HOLD))
        if not math.isfinite(error) or error > 1.0:
            return math.inf, flight, notices
        worst = max(worst, error)
        if record.result is not None and record.result.notice is not None:
            notices.append(record.result.notice)
    return worst, flight, notices


def test_the_gust_set_60_ms_late_at_12_5_hz_diverges_alone_and_holds_with_the_guard():
    alone, _, _ = hold(0.06, 12.5, guarded=False)
    assert math.isinf(alone)
    worst, flight, notices = hold(0.06, 12.5, guarded=True)
    # Bounded (the fallback on a 12.5 Hz sensor is no prompt sensor's 0.1 m): 0.68 m.
    assert worst < 0.8, worst
    assert flight.late.engaged and flight.controller is flight.late.fallback
    assert len(notices) == 1 and notices[0].startswith('odometry 140 ms late')


def test_the_gust_set_80_ms_late_at_50_hz_is_not_handed_over_and_flies_as_without_it():
    alone, plain, _ = hold(0.08, 0.0, guarded=False, seconds=3.0)
    guarded, flight, notices = hold(0.08, 0.0, guarded=True, seconds=3.0)
    assert notices == [] and not flight.late.engaged
    assert flight.controller is not flight.late.fallback
    # Bit for bit: the same largest error and the same last odometry.
    assert guarded == alone < 0.1
    assert np.array_equal(flight.last_position, plain.last_position)
