"""The sensing loop's pieces: the plan found blocked when a scan shows an obstacle on it
(and not when it shows one beside it), the rest of a plan from the vehicle on, the
nearest returns for the reactive layer, and a plan made on the map as built, with the
unknown cells planned occupied when there is a way through the known free ones."""

import math
from types import SimpleNamespace

import numpy as np

from apf_planner.mapping import MappingSettings
from apf_planner.planner import plan
from apf_planner.sensed import SensedPlanner, remaining_plan
from apf_world.lidar import NEAREST_RETURNS, LidarSettings, Scan, nearest_returns, scan_world
from apf_world.scenario import parse_scenario
from apf_world.world import World

RAW = {
    'name': 'sensed',
    'field': {'size': [10.0, 6.0]},
    'start': [1.0, 3.0],
    'goal': [9.0, 3.0],
    'planner': {'robot_radius': 0.37},
}


def state(x, y):
    return SimpleNamespace(position=np.array([x, y, 1.0]), euler=(0.0, 0.0, 0.0))


def sensed(obstacles, **mapping):
    scenario = parse_scenario({**RAW, 'obstacles': obstacles, 'sensing': {'mode': 'lidar'}})
    world = World(scenario, 0.3)
    lidar = LidarSettings(beams=360, range_max=8.0, noise=0.0)
    planner = SensedPlanner(
        scenario,
        lambda t, p, yaw: scan_world(world, lidar, p, yaw, t),
        lidar.period,
        mapping=MappingSettings(**mapping),
        vehicle_radius=0.3,
    )
    return scenario, planner


def test_the_planner_is_told_nothing_of_the_obstacles():
    _, planner = sensed([{'name': 'wall', 'polygon': [[4, 0], [4.4, 0], [4.4, 5], [4, 5]]}])
    assert planner.told.obstacles == () and planner.told.occupancy is None
    # before any scan, the optimistic map is all free: the plan goes straight through
    points = planner.waypoints(np.array([1.0, 3.0]), ())
    assert abs(points[-1, 0] - 9.0) < 0.1 and np.allclose(points[:, 1], 3.0)


def test_a_scan_finds_the_straight_plan_blocked_and_the_replan_clears_it():
    wall = {'name': 'wall', 'polygon': [[4, 0], [4.4, 0], [4.4, 5], [4, 5]]}
    scenario, planner = sensed([wall])
    planner.waypoints(np.array([1.0, 3.0]), ())
    returns, blocked = planner.sense(0.0, state(1.0, 3.0))
    assert blocked and planner.blocked == 1
    # the obstacle is 3 m off, beyond the returns' reach: what is handed is the west wall
    assert returns and all(abs(o.center[0]) < 1e-9 for o in returns)
    points = planner.waypoints(np.array([1.0, 3.0]), ())
    assert max(points[:, 1]) > 5.0  # over the top of the wall, where the scan saw room
    truth = scenario.obstacles[0].signed_distance(points[:, :2]).min()
    assert truth > scenario.planner.robot_radius - 0.1
    assert not planner.sense(0.1, state(1.0, 3.0))[1]  # the new plan is clear


def test_an_obstacle_beside_the_plan_does_not_block_it():
    _, planner = sensed([{'name': 'side', 'circle': {'center': [5.0, 1.2], 'radius': 0.5}}])
    planner.waypoints(np.array([1.0, 3.0]), ())
    assert not planner.sense(0.0, state(1.0, 3.0))[1]


def test_unknown_planned_occupied_plans_through_the_known_free_cells():
    _, planner = sensed([], unknown_is_free=False)
    planner.sense(0.0, state(1.0, 3.0))  # sees the whole room: the goal's cell is known free
    points = planner.waypoints(np.array([1.0, 3.0]), ())
    assert np.linalg.norm(points[-1, :2] - [9.0, 3.0]) < 0.11


def test_the_rest_of_a_plan_starts_at_its_point_nearest_the_vehicle():
    plan = np.array([[0.0, 0.0], [4.0, 0.0], [4.0, 4.0]])
    rest = remaining_plan(plan, np.array([3.0, 0.5]))
    np.testing.assert_allclose(rest, [[3.0, 0.0], [4.0, 0.0], [4.0, 4.0]])
    np.testing.assert_allclose(remaining_plan(plan, np.array([4.5, 3.0]))[0], [4.0, 3.0])


def test_the_nearest_returns_within_reach_nearest_first():
    angles = np.linspace(0.0, 2 * math.pi, 40, endpoint=False)
    ranges = np.linspace(0.5, 3.0, 40)  # within RETURN_REACH up to index 24
    ranges[3], ranges[5] = np.nan, np.inf
    scan = Scan(0.0, np.array([1.0, 1.0]), 0.0, angles, ranges, 8.0)
    returns = nearest_returns(scan, 0.6)
    assert len(returns) == NEAREST_RETURNS
    distances = [float(np.linalg.norm(o.center - [1.0, 1.0])) for o in returns]
    assert distances == sorted(distances) and distances[0] == 0.5
    assert all(not o.is_moving and o.repulsive_gain == 0.6 for o in returns)


def test_a_passage_the_map_narrows_is_planned_at_the_vehicle_s_own_radius():
    # Two blocks 0.8 m apart: wide enough for the robot of 0.37 m, but their cells, squares
    # of 0.1 m, narrow the gap the map has; the plan goes through at the vehicle's radius.
    blocks = [
        {'name': 'low', 'polygon': [[4.0, 0.0], [5.0, 0.0], [5.0, 2.63], [4.0, 2.63]]},
        {'name': 'high', 'polygon': [[4.0, 3.43], [5.0, 3.43], [5.0, 6.0], [4.0, 6.0]]},
    ]
    scenario, planner = sensed(blocks)
    for k, x in enumerate((1.0, 2.0, 3.0)):
        planner.sense(0.1 * k, state(x, 3.0))
    full = planner.planning_scenario(np.array([3.0, 3.0]))
    assert full.planner.robot_radius == 0.37
    assert not plan(full, start=np.array([3.0, 3.0])).success  # the map's gap is too narrow
    narrow = planner.planning_scenario(np.array([3.0, 3.0]), 'narrow')
    assert narrow.planner.robot_radius < 0.37
    points = planner.waypoints(np.array([3.0, 3.0]), ())
    assert np.linalg.norm(points[-1, :2] - [9.0, 3.0]) < 0.11
    truth = min(float(o.signed_distance(points[:, :2]).min()) for o in scenario.obstacles)
    assert truth > 0.3216  # clear of the true blocks by the vehicle's sphere
    assert planner.stands
