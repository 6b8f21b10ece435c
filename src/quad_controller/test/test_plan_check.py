"""Plans from an untrusted peer (no ROS): the checks of plan_check, the trajectory's caps,
and what FlightController does with a refused plan (flies on along the previous one, or
holds)."""

import tracemalloc

import numpy as np
import pytest

from apf_world.scenario import load_scenario, paper_scenario
from quad_controller.flight import HOLDING, TRACKING, FlightController
from quad_controller.plan_check import (
    MALFORMED,
    NOT_FINITE,
    OBSTACLE,
    OUT_OF_BOUNDS,
    TOO_DENSE,
    TOO_LONG,
    UNFLYABLE,
    KnownWorld,
    PlanLimits,
    PlanRefusedError,
    checked_waypoints,
)
from quad_controller.trajectory import (
    MAX_SAMPLES,
    TrajectoryError,
    TrajectoryLimits,
    design_trajectory,
)
from quad_model.vehicle import VehicleParams, vehicle_radius

PARAMS = VehicleParams()
RADIUS = vehicle_radius(PARAMS)  # 0.322 m
PAPER = KnownWorld(paper_scenario(), RADIUS)
LIMITS = PlanLimits()
AT_REST = (np.zeros(3), np.eye(3), np.zeros(3))  # velocity, rotation, body rates


def refused(kind, waypoints, limits=LIMITS, world=None):
    with pytest.raises(PlanRefusedError) as info:
        points = checked_waypoints(np.asarray(waypoints, dtype=float), limits)
        if world is not None:
            world.check(points)
    assert info.value.kind == kind, str(info.value)
    return str(info.value)


@pytest.mark.parametrize(
    ('waypoints', 'kind', 'named'),
    [
        (np.zeros((0, 3)), MALFORMED, 'N >= 1'),
        (np.zeros((3, 2)), MALFORMED, '(3, 2)'),
        ([[1.0, 1.0, 1.0], [np.nan, 1.0, 1.0]], NOT_FINITE, 'waypoint 1'),
        ([[1.0, 1.0, np.inf]], NOT_FINITE, 'waypoint 0'),
        ([[0.0, 0.0, 1.0], [1e9, 1e9, 1.0]], TOO_LONG, 'max_plan_length 1000'),
        # 1e308 apart: the length overflows to inf, which is too long too.
        ([[-1e308, 0.0, 1.0], [1e308, 0.0, 1.0]], TOO_LONG, 'inf'),
        ([[1.0, 1.0, 1.0], [1.0 + 1e-5, 1.0, 1.0], [2.0, 1.0, 1.0]], TOO_DENSE, '1e-05 m apart'),
    ],
)
def test_plans_that_need_no_world_to_be_refused(waypoints, kind, named):
    assert named in refused(kind, waypoints)


def test_the_waypoint_count_is_checked_before_anything_that_grows_with_it():
    message = refused(TOO_LONG, np.ones((11, 3)), PlanLimits(max_waypoints=10))
    assert '11 waypoints, more than max_plan_waypoints 10' in message


def test_exact_repeats_are_dropped_not_refused():
    points = checked_waypoints(
        np.array([[1.0, 1.0, 1.0], [1.0, 1.0, 1.0], [2.0, 1.0, 1.0], [2.0, 1.0, 1.0]]), LIMITS
    )
    assert points.tolist() == [[1.0, 1.0, 1.0], [2.0, 1.0, 1.0]]


@pytest.mark.parametrize(
    ('waypoints', 'named'),
    [
        ([[1e9, 1e9, 1.0]], 'waypoint 0 (1e+09, 1e+09, 1) is outside the field [0, 14] x [0, 6]'),
        ([[1.0, 1.0, 1.0], [1.0, -0.5, 1.0]], 'waypoint 1 (1, -0.5, 1) is outside the field'),
        ([[1.0, 1.0, 1.0], [2.0, 1.0, 0.1]], 'below the vehicle radius 0.322 m above the ground'),
        ([[1.0, 1.0, 1.0], [2.0, 1.0, 3.5]], "above the world's ceiling 3 m"),
    ],
)
def test_plans_out_of_bounds_are_refused(waypoints, named):
    assert named in refused(OUT_OF_BOUNDS, waypoints, world=PAPER)


def test_a_plan_through_an_obstacle_or_along_a_wall_is_refused_naming_it():
    # Obstacle 'left': centre (2.97, 2.97), radius 0.7.
    through = [[1.0, 1.0, 1.0], [2.97, 2.97, 1.0], [5.0, 4.0, 1.0]]
    assert 'segment 0 (1, 1) -> (2.97, 2.97) passes -0.700 m from left' in refused(
        OBSTACLE, through, world=PAPER
    )
    # Outside the obstacle but within the vehicle's radius of it.
    grazing = [[1.0, 2.97 - 0.7 - 0.2, 1.0], [5.0, 2.97 - 0.7 - 0.2, 1.0]]
    assert 'passes 0.200 m from left, within the vehicle radius 0.322 m' in refused(
        OBSTACLE, grazing, world=PAPER
    )
    along_the_wall = [[1.0, 0.2, 1.0], [5.0, 0.2, 1.0]]
    assert 'from wall_south' in refused(OBSTACLE, along_the_wall, world=PAPER)


def test_moving_obstacles_are_not_checked(tmp_path):
    path = tmp_path / 'drift.yaml'
    path.write_text(
        'name: drift\nfield: {size: [8.0, 4.0]}\nstart: [1.0, 2.0]\ngoal: [7.0, 2.0]\n'
        'obstacles:\n'
        '  - {name: drifter, circle: {center: [4.0, 2.0], radius: 0.3}, velocity: [0.0, 0.1]}\n'
        '  - {name: post, circle: {center: [6.0, 3.0], radius: 0.3}}\n'
    )
    world = KnownWorld(load_scenario(path), RADIUS)
    assert world.moving == 1
    world.check(np.array([[1.0, 2.0, 1.0], [7.0, 2.0, 1.0]]))  # through the drifter's start
    assert 'from post' in refused(OBSTACLE, [[1.0, 3.0, 1.0], [7.0, 3.0, 1.0]], world=world)


def test_a_trajectory_design_never_allocates_for_a_huge_path():
    tracemalloc.start()
    try:
        with pytest.raises(TrajectoryError, match='arc-length nodes'):
            design_trajectory(np.array([[0.0, 0.0, 1.0], [1e9, 1e9, 1.0]]))
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert peak < 10e6  # bytes; uncapped it asked for about 1 TiB


def test_a_slow_long_trajectory_is_refused_by_its_sample_cap():
    # 6 km at 0.05 m/s would be 120,000 s of flight: more samples than the cap.
    slow = TrajectoryLimits(max_speed=0.05)
    with pytest.raises(TrajectoryError, match=f'more than {MAX_SAMPLES}'):
        design_trajectory(np.array([[0.0, 0.0, 1.0], [6000.0, 0.0, 1.0]]), slow)


def flying_controller(world=PAPER, limits=LIMITS):
    """A controller flying a clear paper plan from (1, 1, 1)."""
    flight = FlightController(PARAMS, plan_limits=limits, world=world)
    flight.on_odometry(0.0, 0.0, np.array([1.0, 1.0, 1.0]), *AT_REST)
    flight.set_plan(np.array([[1.0, 1.0, 1.0], [5.0, 1.0, 1.0]]), 0.0)
    assert flight.trajectory is not None
    return flight


def test_a_refused_plan_leaves_the_flight_as_it_was():
    flight = flying_controller()
    trajectory, plan = flight.trajectory, flight.plan
    for waypoints in ([[1e9, 1e9, 1.0]], [[1.0, 1.0, 1.0], [2.97, 2.97, 1.0]], [[np.nan] * 3]):
        with pytest.raises(PlanRefusedError):
            flight.set_plan(np.array(waypoints), 1.0)
    assert flight.trajectory is trajectory and flight.plan is plan
    assert flight.plans_refused == 3
    assert flight.refusals == {OUT_OF_BOUNDS: 1, OBSTACLE: 1, NOT_FINITE: 1}
    step = flight.on_odometry(1.0, 1.0, trajectory.sample(1.0).position, *AT_REST)
    assert step.mode == TRACKING and step.refused is None


def test_the_link_onto_a_new_plan_is_checked_too():
    flight = flying_controller()
    # Clear in itself, but the vehicle (on y = 1, x < 2) would cut through 'left' to it.
    beyond = np.array([[3.0, 4.2, 1.0], [6.0, 4.2, 1.0]])
    PAPER.check(beyond)
    with pytest.raises(PlanRefusedError, match='the link from the vehicle onto the plan'):
        flight.set_plan(beyond, 0.5)
    assert flight.refusals == {OBSTACLE: 1}


def test_a_plan_that_cannot_be_designed_is_refused_and_counted():
    # Without a world and with no length limit, only the design's caps stop it.
    limits = PlanLimits(max_length=1e12)
    flight = flying_controller(world=None, limits=limits)
    trajectory = flight.trajectory
    with pytest.raises(PlanRefusedError, match='arc-length nodes') as info:
        flight.set_plan(np.array([[1.0, 1.0, 1.0], [1e9, 1.0, 1.0]]), 0.5)
    assert info.value.kind == UNFLYABLE and flight.trajectory is trajectory


def test_a_plan_whose_design_fails_at_the_first_odometry_is_dropped_and_the_vehicle_holds():
    # The plan comes before any odometry; the vehicle then turns out to be on the far side
    # of 'left', so the link onto the plan crosses it.
    flight = FlightController(PARAMS, world=PAPER)
    flight.set_plan(np.array([[1.0, 1.0, 1.0], [5.0, 1.0, 1.0]]), 0.0)
    here = np.array([3.5, 4.5, 1.0])
    step = flight.on_odometry(0.0, 0.0, here, *AT_REST)
    assert step.refused is not None and step.refused.kind == OBSTACLE
    assert flight.plan is None and flight.trajectory is None and step.mode == HOLDING
    assert step.reference.position.tolist() == here.tolist()
    assert flight.plans_refused == 1
