"""The controller core flying the simulator's dynamics core (no ROS): hover, steps, paths,
yaw, replanning, the failsafe."""

import numpy as np
import pytest

from quad_controller.closed_loop import fly
from quad_controller.control import NestedPDController
from quad_controller.flight import FAILSAFE, TRACKING, FlightController
from quad_controller.trajectory import ReferencePoint, design_trajectory
from quad_model.vehicle import VehicleParams
from quad_sim.dynamics import QuadrotorDynamics

PARAMS = VehicleParams()
DYN = QuadrotorDynamics(PARAMS)
LINE = np.array([[1.0, 1.0, 1.0], [9.0, 1.0, 1.0]])
L_PATH = np.array([[1.0, 1.0, 1.0], [5.0, 1.0, 1.0], [5.0, 4.0, 1.0]])
HOVER = PARAMS.hover_rotor_speed


def duration_of(plan):
    return design_trajectory(plan).duration


def flight_on(plan, yaw=0.0, **kwargs):
    flight = FlightController(PARAMS, **kwargs)
    flight.set_plan(plan, 0.0)
    return flight, DYN.hover_state(plan[0], yaw)


def test_hover_holds():
    flight, state = flight_on(np.array([[2.0, 3.0, 1.0]]))
    state, log = fly(flight, DYN, state, 10.0)
    assert log.tracking_error.max() < 1e-6
    assert np.abs(log.euler).max() < 1e-6
    np.testing.assert_allclose(log.rotor_speeds, HOVER, rtol=1e-9)


@pytest.mark.parametrize('axis', [0, 1, 2])
def test_one_metre_step_settles_with_bounded_overshoot(axis):
    """A raw 1 m step of the reference (no trajectory): Table II's kp = kd = 1 give
    zeta = 0.5 (16 % overshoot alone); the attitude and motor lags add some in x and y."""
    controller = NestedPDController(PARAMS)
    state = DYN.hover_state([0.0, 0.0, 1.0])
    target = np.array([0.0, 0.0, 1.0])
    target[axis] += 1.0
    ref = ReferencePoint.hold(0.0, target, 0.0)
    trace = []
    for _ in range(2000):  # 20 s at 100 Hz
        out = controller.compute(ref, state.position, state.velocity, state.rotation,
                                 state.body_rates)  # fmt: skip
        state = DYN.step(state, out.rotor_speeds, 0.001, 10)
        trace.append(state.position.copy())
    trace = np.array(trace)
    overshoot = trace[:, axis].max() - target[axis]
    assert 0.05 < overshoot < (0.35 if axis < 2 else 0.25)
    # Settled: within 2 cm from 12 s on, and the other axes barely disturbed.
    assert np.abs(trace[1200:] - target).max() < 0.02
    others = [i for i in range(3) if i != axis]
    assert np.abs(trace[:, others] - target[others]).max() < 0.01


@pytest.mark.parametrize(
    ('plan', 'rmse_bound', 'max_bound'), [(LINE, 0.02, 0.05), (L_PATH, 0.025, 0.06)]
)
def test_paths_are_tracked(plan, rmse_bound, max_bound):
    """Stated bounds: straight line RMSE < 2 cm (max 5 cm), L path RMSE < 2.5 cm (max
    6 cm), against the reference, at the default gains and limits (measured: 1.0 and
    1.3 cm RMSE, 2.9 and 3.7 cm max)."""
    flight, state = flight_on(plan)
    state, log = fly(flight, DYN, state, duration_of(plan) + 3.0)
    assert log.rmse() < rmse_bound
    assert log.tracking_error.max() < max_bound
    assert np.linalg.norm(state.position - plan[-1]) < 0.02
    assert np.linalg.norm(state.velocity) < 0.03
    assert all(mode == TRACKING for mode in log.modes)


def test_yaw_holds_along_a_path():
    flight, state = flight_on(L_PATH, yaw=0.7)
    state, log = fly(flight, DYN, state, duration_of(L_PATH) + 2.0)
    np.testing.assert_allclose(log.reference_yaw, 0.7)
    assert np.abs(log.euler[:, 2] - 0.7).max() < 0.005
    assert log.rmse() < 0.025  # eq. 12 with the yaw rotation: same tracking as at yaw 0


def test_replan_in_flight_starts_from_the_current_reference():
    flight, state = flight_on(LINE)
    state, _first = fly(flight, DYN, state, 4.0)
    before = flight.reference(4.0)
    new_plan = np.array([[4.0, 1.0, 1.0], [4.0, 4.0, 1.5]])
    flight.set_plan(new_plan, 4.0)
    after = flight.reference(4.0)
    assert np.linalg.norm(after.position - before.position) < 1e-3
    assert np.linalg.norm(after.velocity - before.velocity) < 0.01
    state, second = fly(flight, DYN, state, flight.trajectory.duration + 4.0, start_time=4.0)
    assert np.abs(np.diff(second.reference, axis=0)).max() < 0.011  # <= v_max dt
    assert second.tracking_error.max() < 0.06
    assert np.linalg.norm(state.position - new_plan[-1]) < 0.01
    assert flight.replans == 1


def test_failsafe_engages_on_stale_odometry_and_resumes():
    flight, state = flight_on(LINE, odom_timeout=0.1)

    def drop(t, odom):  # odometry stops between 3 and 4 s
        return None if 3.0 <= t < 4.0 else odom

    state, log = fly(flight, DYN, state, 20.0, corrupt=drop)
    modes = np.array(log.modes)
    failsafe = np.flatnonzero(modes == FAILSAFE)
    # Engaged by the timer once the last odometry (t = 2.99) is older than the timeout.
    assert log.time[failsafe[0]] == pytest.approx(3.10, abs=0.011)
    assert log.time[failsafe[-1]] < 4.0
    # While in failsafe: exactly the hover speeds (m g, no moment), never NaN.
    np.testing.assert_allclose(log.rotor_speeds[failsafe], HOVER, rtol=1e-12)
    assert np.all(np.isfinite(log.rotor_speeds))
    # The reference holds the last good position (a jump when the failsafe engages, by
    # what the reference moved since), and the flight goes on from there without a jump.
    hold = log.position[failsafe[0] - 11]  # the state of the last odometry, t = 2.99
    np.testing.assert_allclose(log.reference[failsafe], np.tile(hold, (len(failsafe), 1)))
    jumps = np.flatnonzero(np.abs(np.diff(log.reference, axis=0)).max(axis=1) > 0.011)
    np.testing.assert_array_equal(jumps, [failsafe[0] - 1])
    assert np.all(modes[log.time >= 4.0] == TRACKING)
    assert np.linalg.norm(state.position - LINE[-1]) < 0.02


def test_failsafe_engages_on_old_stamps():
    flight, state = flight_on(LINE, odom_timeout=0.1)

    def delay(t, odom):  # odometry arrives 0.5 s late between 2 and 2.5 s
        if 2.0 <= t < 2.5:
            odom['stamp'] = t - 0.5
        return odom

    state, log = fly(flight, DYN, state, 5.0, corrupt=delay)
    modes = np.array(log.modes)
    assert np.all(modes[(log.time >= 2.0) & (log.time < 2.5)] == FAILSAFE)
    assert np.all(modes[log.time >= 2.5] == TRACKING)
    np.testing.assert_allclose(log.rotor_speeds[modes == FAILSAFE], HOVER, rtol=1e-12)


@pytest.mark.parametrize(('age', 'stale'), [(0.1, False), (0.3, False), (0.101, True)])
def test_odometry_exactly_as_old_as_the_timeout_is_not_stale(age, stale):
    # 1.0 - 0.9 is 0.09999999999999998 and 3.1 - 3.0 is 0.10000000000000009: the age is
    # judged to the stamps' nanosecond, not to a float rounding.
    flight, state = flight_on(LINE, odom_timeout=age if not stale else 0.1)
    late = age if not stale else 0.101

    def delay(t, odom):  # every odometry message arrives `late` s after its stamp
        odom['stamp'] = t - late
        return odom

    _, log = fly(flight, DYN, state, 4.0, corrupt=delay)
    assert (FAILSAFE in log.modes) is stale


@pytest.mark.parametrize('field', ['position', 'velocity', 'rotation', 'body_rates', 'stamp'])
def test_failsafe_engages_on_nan_odometry(field):
    flight, state = flight_on(L_PATH)
    events = []

    def poison(t, odom):
        if 2.0 <= t < 2.3:
            if field == 'stamp':
                odom['stamp'] = float('nan')
            else:
                odom[field] = np.full_like(odom[field], np.nan)
        return odom

    original = flight.on_odometry

    def record(*args):
        result = original(*args)
        if result.event:
            events.append(result.event)
        return result

    flight.on_odometry = record
    state, log = fly(flight, DYN, state, duration_of(L_PATH) + 3.0, corrupt=poison)
    modes = np.array(log.modes)
    bad = (log.time >= 2.0) & (log.time < 2.3)
    assert np.all(modes[bad] == FAILSAFE)
    assert np.all(modes[~bad] == TRACKING)
    np.testing.assert_allclose(log.rotor_speeds[bad], HOVER, rtol=1e-12)
    assert np.all(np.isfinite(log.rotor_speeds)) and np.all(np.isfinite(log.reference))
    assert events == ['failsafe: non-finite odometry', 'resumed']  # warned once
    assert np.linalg.norm(state.position - L_PATH[-1]) < 0.02
