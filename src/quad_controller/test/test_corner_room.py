"""Corners cut by the room the known world leaves: open corners faster, corners by an
obstacle no closer to it than ``corner_tolerance`` allows."""

import numpy as np
import pytest

from apf_world.clearance import point_segment_distance
from apf_world.scenario import Obstacle, PlannerSettings, Scenario
from quad_controller.flight import FlightController
from quad_controller.plan_check import CORNER_MARGIN, KnownWorld
from quad_controller.trajectory import (
    TrajectoryLimits,
    _window_min,
    corner_tolerances,
    design_from_state,
    design_trajectory,
)
from quad_model.vehicle import load_vehicle_params

RADIUS = 0.32
L_PATH = np.array([[2.0, 2.0, 1.0], [8.0, 2.0, 1.0], [8.0, 8.0, 1.0]])
OPEN = lambda points: np.full(len(points), 10.0)  # noqa: E731 (nothing near anywhere)


def distance_to_polyline(points, polyline):
    return point_segment_distance(points[:, None], polyline[None, :-1], polyline[None, 1:]).min(1)


def reference(trajectory):
    times = np.arange(trajectory.start_time, trajectory.end_time, 0.01)
    return trajectory.sample_many(times)[0]


def scenario(obstacles=()):
    return Scenario(
        'room', np.array([12.0, 12.0]), np.array([2.0, 2.0]), np.array([8.0, 8.0]), 1.0,
        tuple(obstacles), PlannerSettings(),
    )  # fmt: skip


def test_window_min_matches_brute_force():
    rng = np.random.default_rng(3)
    for n in (1, 2, 7, 100, 1000):
        values = rng.normal(size=n)
        s = np.cumsum(rng.uniform(0.0, 0.2, size=n))
        for half in (0.0, 0.05, 0.5, 5.0):
            brute = [values[np.abs(s - si) <= half].min() for si in s]
            np.testing.assert_array_equal(_window_min(values, s, half), brute)


def test_tolerance_is_the_least_room_nearby_within_the_bounds():
    limits = TrajectoryLimits(corner_tolerance=0.1, open_corner_tolerance=0.3)
    x = np.linspace(0.0, 10.0, 11)  # vertices 1 m apart: the room is measured between them
    points = np.column_stack([x, np.zeros_like(x), np.ones_like(x)])

    def room(p):  # one tight spot at x = 5.45, between two vertices
        return np.where(np.abs(p[:, 0] - 5.45) < 0.06, 0.15, 2.0)

    tol = corner_tolerances(points, limits, room)
    n1, n2 = limits.filter_lengths
    reach = 0.5 * (n1 + n2) * limits.sample_period * limits.max_speed
    near = np.abs(x - 5.45) <= reach - 0.1
    assert near.sum() >= 2
    assert np.allclose(tol[near], 0.15)
    assert np.allclose(tol[np.abs(x - 5.45) > reach + 0.1], 0.3)
    assert corner_tolerances(points, limits, None) == 0.1
    assert np.all(corner_tolerances(points, limits, lambda p: np.full(len(p), -1.0)) == 0.1)
    # An open tolerance below corner_tolerance is corner_tolerance.
    low = TrajectoryLimits(corner_tolerance=0.1, open_corner_tolerance=0.05)
    assert np.all(corner_tolerances(points, low, room) == 0.1)


def test_open_corner_is_flown_faster_and_cut_within_the_open_tolerance():
    limits = TrajectoryLimits()
    tight = design_trajectory(L_PATH, limits)
    wide = design_trajectory(L_PATH, limits, corner_room=OPEN)
    assert wide.duration < tight.duration - 0.5
    deviation = distance_to_polyline(reference(wide), L_PATH).max()
    assert limits.corner_tolerance * 1.2 < deviation <= 1.2 * limits.open_corner_tolerance
    # No room anywhere: the design of corner_tolerance, exactly.
    none = design_trajectory(L_PATH, limits, corner_room=lambda p: np.zeros(len(p)))
    np.testing.assert_array_equal(reference(none), reference(tight))


def test_room_is_the_clearance_less_the_radius_and_margin():
    world = KnownWorld(scenario([Obstacle('post', 1.0, center=np.array([6.0, 6.0]), radius=0.5)]),
                       RADIUS)  # fmt: skip
    points = np.array([[6.0, 7.5, 1.0], [6.0, 10.0, 1.0], [0.5, 6.0, 1.0]])
    expected = np.array([1.0, 2.0, 0.5]) - RADIUS - CORNER_MARGIN
    np.testing.assert_allclose(world.corner_room(points), expected, atol=1e-9)


@pytest.mark.parametrize('side', ['inside', 'outside'])
def test_a_corner_round_an_obstacle_keeps_the_margin(side):
    # A post just inside the corner of the L: the cut goes towards it.
    post = np.array([7.3, 2.7]) if side == 'inside' else np.array([8.9, 1.1])
    world = KnownWorld(scenario([Obstacle('post', 1.0, center=post, radius=0.2)]), RADIUS)
    limits = TrajectoryLimits()
    trajectory = design_trajectory(L_PATH, limits, corner_room=world.corner_room)
    gap = np.linalg.norm(reference(trajectory)[:, :2] - post, axis=1).min() - 0.2
    plain = design_trajectory(L_PATH, limits)
    plain_gap = np.linalg.norm(reference(plain)[:, :2] - post, axis=1).min() - 0.2
    # Never nearer than the design of corner_tolerance alone, and clear of the vehicle.
    assert gap >= min(plain_gap, RADIUS + CORNER_MARGIN) - 0.02
    assert gap > RADIUS


def test_replans_and_designs_from_state_keep_the_room():
    limits = TrajectoryLimits()
    first = design_trajectory(L_PATH, limits, corner_room=OPEN)
    again = first.replanned(L_PATH, first.start_time + 1.0)
    assert again.corner_room is OPEN
    assert again.replanned(L_PATH, 2.0, TrajectoryLimits(max_speed=0.8)).corner_room is OPEN
    moving = design_from_state(L_PATH, limits, L_PATH[0], np.array([0.5, 0.0, 0.0]), 0.0,
                               corner_room=OPEN)  # fmt: skip
    plain = design_from_state(L_PATH, limits, L_PATH[0], np.array([0.5, 0.0, 0.0]), 0.0)
    assert moving.duration < plain.duration - 0.5


def test_the_flight_controller_cuts_by_its_known_world():
    params = load_vehicle_params(None)
    points = L_PATH.copy()
    with_world = FlightController(params, world=KnownWorld(scenario(), RADIUS))
    without = FlightController(params)
    durations = []
    for flight in (with_world, without):
        flight.on_odometry(0.0, 0.0, points[0], np.zeros(3), np.eye(3), np.zeros(3))
        flight.set_plan(points, 0.0)
        durations.append(flight.trajectory.duration)
    assert durations[0] < durations[1] - 0.5
