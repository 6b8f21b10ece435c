"""The lockstep system: the schedule of its replans and world updates, the replan-sync
rule (a plan takes effect its latency after the check), the other vehicles as the
obstacles each one sees, contacts between vehicles, the goal's hover rule and the
odometry sensor between the true state and the controller."""

from __future__ import annotations

import numpy as np
import pytest

from apf_world.odometry import OdometrySettings
from apf_world.scenario import Obstacle, PlannerSettings, Scenario
from apf_world.world import World
from quad_controller.flight import FlightController
from quad_controller.lockstep import (
    VEHICLE,
    LockstepSettings,
    LockstepSystem,
    LockstepVehicle,
    scenario_flight,
)
from quad_model.vehicle import load_vehicle_params, vehicle_radius
from quad_sim.dynamics import QuadrotorDynamics, QuadState
from quad_sim.odometry_sensor import OdometrySensor
from quad_sim.simulation import Simulation

PARAMS = load_vehicle_params(None)
RADIUS = vehicle_radius(PARAMS)
ALTITUDE = 1.0


class LinePlanner:
    """A planner that goes straight to ``goal`` and remembers what it was asked."""

    def __init__(self, goal) -> None:
        self.goal = np.asarray(goal, float)
        self.plans = 0
        self.asked: list[tuple[np.ndarray, tuple[Obstacle, ...]]] = []

    def waypoints(self, position, obstacles) -> np.ndarray:
        self.plans += 1
        self.asked.append((np.array(position), tuple(obstacles)))
        points = np.linspace(position, self.goal, 20)
        return np.column_stack([points, np.full(len(points), ALTITUDE)])


class WatchedFlight(FlightController):
    """A controller that notes when it was handed plans and obstacles."""

    def __init__(self, *args, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        self.plans_at: list[float] = []
        self.obstacles_at: list[float] = []

    def set_plan(self, waypoints, now):
        self.plans_at.append(now)
        return super().set_plan(waypoints, now)

    def set_obstacles(self, stamp, obstacles):
        self.obstacles_at.append(stamp)
        return super().set_obstacles(stamp, obstacles)


def field(obstacles=()) -> Scenario:
    return Scenario(
        'test', np.array([10.0, 6.0]), np.array([1.0, 3.0]), np.array([8.0, 3.0]), ALTITUDE,
        tuple(obstacles), PlannerSettings(),
    )  # fmt: skip


def vehicle(scenario, name, start, goal, planner=None) -> LockstepVehicle:
    sim = Simulation(
        QuadrotorDynamics(PARAMS),
        World(scenario, RADIUS),
        QuadState.hover([*start, ALTITUDE], PARAMS),
        0.001,
    )
    flight = WatchedFlight(PARAMS, world=None)
    goal = None if goal is None else np.asarray(goal, float)
    return LockstepVehicle(name, flight, sim, planner, goal=goal)


def test_a_static_world_is_planned_once_a_moving_one_at_every_check():
    mover = Obstacle('mover', 1.0, center=np.array([5.0, 1.0]), radius=0.3,
                     velocity=np.array([0.0, 0.2]))  # fmt: skip
    counts = {}
    for name, obstacles in (('static', ()), ('moving', (mover,))):
        scenario = field(obstacles)
        planner = LinePlanner(scenario.goal)
        one = vehicle(scenario, 'uav1', scenario.start, None, planner)
        system = LockstepSystem([one], LockstepSettings(), vehicle_radius=RADIUS)
        system.run(2.0)
        counts[name] = planner.plans
        # The obstacles go to the controller every world period (0.1 s), stamped.
        assert one.flight.obstacles_at == pytest.approx(np.arange(20) * 0.1)
    assert counts == {'static': 1, 'moving': 4}  # checks at 0, 0.5, 1.0 and 1.5 s


def test_a_plan_takes_effect_its_latency_after_the_check():
    scenario = field()
    for latency, expected in ((0.0, [0.0, 0.5, 1.0]), (0.1, [0.1, 0.6, 1.1])):
        a = vehicle(scenario, 'uav1', [1.0, 2.0], None, LinePlanner([8.0, 2.0]))
        b = vehicle(scenario, 'uav2', [1.0, 4.0], None, LinePlanner([8.0, 4.0]))
        settings = LockstepSettings(planning_latency=latency)
        system = LockstepSystem([a, b], settings, vehicle_radius=RADIUS)
        system.run(1.2)
        # Another vehicle moves: a check every replan period, each plan handed over at
        # the first period at or after its check + latency.
        assert a.flight.plans_at == pytest.approx(expected)
        # Each planned from the odometry of its check: the start-up plan from the start.
        np.testing.assert_allclose(a.planner.asked[0][0], [1.0, 2.0])


def test_each_vehicle_sees_the_others_as_circles_of_the_collision_radius():
    scenario = field()
    a = vehicle(scenario, 'uav1', [1.0, 2.0], None, LinePlanner([8.0, 2.0]))
    b = vehicle(scenario, 'uav2', [1.0, 4.0], None, LinePlanner([8.0, 4.0]))
    system = LockstepSystem([a, b], vehicle_radius=RADIUS, repulsive_gain=0.7)
    system.step()
    (seen,) = a.planner.asked[0][1]
    assert (seen.name, seen.vehicle, seen.radius) == ('uav2', True, RADIUS)
    assert seen.repulsive_gain == 0.7
    np.testing.assert_allclose(seen.center, [1.0, 4.0])
    np.testing.assert_allclose(seen.velocity, [0.0, 0.0])
    assert [o.name for o in b.planner.asked[0][1]] == ['uav1']


def test_two_vehicles_whose_spheres_overlap_are_a_contact_of_both_and_stop():
    scenario = field()
    a = vehicle(scenario, 'uav1', [3.0, 3.0], [8.0, 3.0])
    b = vehicle(scenario, 'uav2', [3.0 + 1.5 * RADIUS, 3.0], [8.0, 4.0])
    system = LockstepSystem([a, b], vehicle_radius=RADIUS)
    assert system.step() != []
    assert (a.contact.kind, a.contact.name, a.contact.time) == (VEHICLE, 'uav2', 0.0)
    assert (b.contact.kind, b.contact.name) == (VEHICLE, 'uav1')
    assert system.closest == pytest.approx(1.5 * RADIUS)
    # Stopped: no more commands, and the run is over (both done).
    assert system.step() == []
    assert system.done


def test_a_vehicle_hovering_at_its_goal_has_reached_it_and_the_run_ends():
    scenario = field()
    flight = scenario_flight(scenario, PARAMS, RADIUS)
    goal = np.array([4.0, 3.0])
    sim = Simulation(QuadrotorDynamics(PARAMS), World(scenario, RADIUS),
                     QuadState.hover([*goal, ALTITUDE], PARAMS), 0.001)  # fmt: skip
    one = LockstepVehicle('uav1', flight, sim, LinePlanner(goal), goal=goal)
    system = LockstepSystem([one], vehicle_radius=RADIUS)
    records = system.run(10.0)
    # The mission's rule: held within the radius, slow, for its hold time (1 s).
    assert one.reached_at == pytest.approx(0.0)
    assert records[-1].time == pytest.approx(1.0)
    assert system.done and one.contact is None


def test_a_lost_odometry_is_the_controllers_timer_and_holds_the_command():
    scenario = field()
    one = vehicle(scenario, 'uav1', [4.0, 3.0], None)
    one.flight.set_plan(np.array([[4.0, 3.0, ALTITUDE], [5.0, 3.0, ALTITUDE]]), 0.0)
    one.sensor = lambda t, odom: None if t >= 0.1 else odom
    system = LockstepSystem([one], vehicle_radius=RADIUS)
    records = system.run(0.3)
    kept = [r.result is not None for r in records]
    assert kept[:5] == [True] * 5
    # The timer answers nothing until the odometry is older than odom_timeout (0.1 s).
    assert not any(kept[5:10])
    assert all(kept[10:]) and records[10].result.mode == 'failsafe'


def sensed_flight(settings: OdometrySettings | None, duration: float = 6.0):
    """The field flown from its start to its goal, through the sensor of ``settings``
    (None: no sensor): the vehicle and the records."""
    scenario = field()
    one = vehicle(scenario, 'uav1', scenario.start, scenario.goal, LinePlanner(scenario.goal))
    lockstep = LockstepSettings(control_period=0.01)
    if settings is not None:
        one.sensor = OdometrySensor(settings, lockstep.control_period)
    system = LockstepSystem([one], lockstep, vehicle_radius=RADIUS)
    return one, system.run(duration)


def test_a_perfect_sensor_flies_the_flight_without_one_to_the_bit():
    _, bare = sensed_flight(None, 2.0)
    _, sensed = sensed_flight(OdometrySettings(seed=4), 2.0)
    assert len(bare) == len(sensed) == 200
    for a, b in zip(bare, sensed, strict=True):
        assert a.state.position.tobytes() == b.state.position.tobytes()
        assert a.result.rotor_speeds.tobytes() == b.result.rotor_speeds.tobytes()
        assert a.odometry_stamp == b.odometry_stamp == a.time


def test_the_controller_answers_delayed_odometry_by_its_stamp_and_holds_between():
    scenario = field()
    one = vehicle(scenario, 'uav1', scenario.start, scenario.goal, LinePlanner(scenario.goal))
    one.sensor = OdometrySensor(OdometrySettings(delay=0.02, rate=50.0), 0.01)
    system = LockstepSystem([one], LockstepSettings(control_period=0.01), vehicle_radius=RADIUS)
    records, commands = [], []
    for _ in range(100):
        before = np.array(one.plant.command, dtype=float)
        records += system.control()
        commands.append((before, np.array(one.plant.command, dtype=float)))
        system.advance()
    # Measured every other period, handed out two periods later, stamped when measured.
    for r in records:
        k = round(r.time / 0.01)
        if k >= 2 and k % 2 == 0:
            assert r.odometry_stamp == pytest.approx(r.time - 0.02, abs=1e-12)
            assert r.result is not None and r.result.mode == 'tracking'
            # The reference is the trajectory's at the odometry's stamp.
            assert r.reference.time == pytest.approx(r.odometry_stamp, abs=1e-12)
        else:
            # Nothing came: no answer, and the simulation holds the command it had.
            assert r.odometry_stamp is None and r.result is None
            before, after = commands[k]
            assert np.array_equal(before, after)
    assert one.sensor.published == 49


def test_a_noisy_late_sensor_still_flies_to_the_goal_measured_against_the_truth():
    settings = OdometrySettings(position_noise=0.01, velocity_noise=0.02, attitude_noise=0.005,
                                delay=0.02, rate=50.0, drop=0.05, seed=7)  # fmt: skip
    one, records = sensed_flight(settings, 12.0)
    assert one.reached_at is not None and one.contact is None
    assert 0 < one.sensor.dropped < one.sensor.measured
    # Tracked against the truth (the records' states): about twice the exact sensor's
    # errors (0.014 m RMSE, 0.029 m max), within three times.
    tracked = [r for r in records if r.result is not None]
    error = [np.linalg.norm(r.state.position - r.reference.position) for r in tracked]
    assert np.sqrt(np.mean(np.square(error))) < 0.042 and max(error) < 0.09


def test_the_planner_plans_from_what_the_sensor_handed_out():
    scenario = field()
    one = vehicle(scenario, 'uav1', scenario.start, None, LinePlanner(scenario.goal))
    one.sensor = OdometrySensor(OdometrySettings(position_noise=0.05, seed=1), 0.02)
    LockstepSystem([one], vehicle_radius=RADIUS).step()
    asked = one.planner.asked[0][0]
    assert np.array_equal(asked, one.seen[:2]) and not np.array_equal(asked, scenario.start)
    assert np.linalg.norm(asked - scenario.start) < 0.3
    # Late: nothing handed out at the start-up check, so the true start.
    late = vehicle(scenario, 'uav1', scenario.start, None, LinePlanner(scenario.goal))
    late.sensor = OdometrySensor(OdometrySettings(position_noise=0.05, delay=0.04), 0.02)
    LockstepSystem([late], vehicle_radius=RADIUS).step()
    assert np.array_equal(late.planner.asked[0][0], scenario.start)
