"""The fleet's give-way rule: narrow points, conflicts in a passage too narrow for two,
the retreat point, waiting and going on."""

from __future__ import annotations

import numpy as np

from apf_planner.give_way import GiveWay, resampled
from apf_planner.vehicle_planner import plan_by_the_rules
from apf_world.scenario import Obstacle, PlannerSettings, Scenario

SETTINGS = PlannerSettings(robot_radius=0.37)
VEHICLE_RADIUS = 0.3216
Y = 3.0  # the corridor's centre line
X0, X1 = 5.0, 9.0  # its ends


def corridor(width: float = 1.8) -> Scenario:
    """A 14 x 6 m field with a corridor of ``width`` from X0 to X1 along y = Y."""
    north = Obstacle('north', 1.0, vertices=np.array(
        [[X0, Y + width / 2], [X1, Y + width / 2], [X1, 5.5], [X0, 5.5]]))  # fmt: skip
    south = Obstacle('south', 1.0, vertices=np.array(
        [[X0, 0.5], [X1, 0.5], [X1, Y - width / 2], [X0, Y - width / 2]]))  # fmt: skip
    return Scenario('corridor', np.array([14.0, 6.0]), np.array([13.0, Y]),
                    np.array([1.0, Y]), 1.0, (north, south), SETTINGS)  # fmt: skip


def vehicle(name: str, x: float, y: float, vx: float = 0.0) -> Obstacle:
    return Obstacle(name, 1.0, center=np.array([x, y]), radius=VEHICLE_RADIUS,
                    velocity=np.array([vx, 0.0]), vehicle=True)  # fmt: skip


def rule(scenario: Scenario, goal=(13.0, Y)) -> GiveWay:
    """uav2's rule: it gives way to uav1, whose goal is ``goal``."""
    return GiveWay(scenario, {'uav1': np.array(goal)})


def test_points_in_a_corridor_too_narrow_for_two_are_narrow_and_in_the_open_not():
    gw = rule(corridor(2.2))
    points, _, tangents = resampled(np.array([[1.0, Y], [13.0, Y]]), 0.1)
    narrow = gw.narrow_points(points, tangents)
    inside = (points[:, 0] > X0 + 0.5) & (points[:, 0] < X1 - 0.5)
    outside = (points[:, 0] < X0 - 1.0) | (points[:, 0] > X1 + 1.0)
    assert narrow[inside].all()
    assert not narrow[outside].any()
    # Wide enough for two abreast: nothing is narrow.
    wide = rule(corridor(2.0 * (gw.abreast + gw.radius + gw.margin) + 0.2))
    assert not wide.narrow_points(points, tangents).any()


def test_head_on_in_a_corridor_the_vehicle_retreats_off_the_other_ones_route():
    scenario = corridor()
    gw = rule(scenario)
    a, b = np.array([10.5, Y]), vehicle('uav1', 3.0, Y, 1.0)
    target = gw.target(a, scenario.goal, (b,))
    assert gw.yielding_to == ('uav1',)
    assert not np.array_equal(target, scenario.goal)
    # Off uav1's route (the centre line here, to its goal at x = 13) by more than
    # abreast, clear of the walls of the corridor, on its own side of it.
    assert abs(target[1] - Y) >= gw.abreast + gw.settings.pocket_margin - 0.1
    assert target[0] > X1
    static = scenario.with_obstacles(scenario.obstacles)
    assert min(float(o.signed_distance(target)[0]) for o in static.obstacles) > gw.radius
    assert np.hypot(*(target - a)) < 2.5  # the nearest such point, not any
    # Kept while it stays clear of the route; given up once uav1 is through.
    again = gw.target(a, scenario.goal, (vehicle('uav1', 4.0, Y, 1.0),))
    np.testing.assert_array_equal(again, target)
    passed = gw.target(target, scenario.goal, (vehicle('uav1', 12.0, Y, 1.0),))
    np.testing.assert_array_equal(passed, scenario.goal)
    assert gw.retreat is None and gw.yielding_to == ()
    assert gw.retreats == 1


def test_no_retreat_in_the_open_nor_behind_a_vehicle_going_the_same_way():
    scenario = corridor()
    open_field = Scenario('open', scenario.field_size, scenario.start, scenario.goal, 1.0, (),
                          SETTINGS)  # fmt: skip
    gw = rule(open_field)
    head_on = vehicle('uav1', 3.0, Y, 1.0)
    np.testing.assert_array_equal(gw.target(np.array([10.5, Y]), open_field.goal, (head_on,)),
                                  open_field.goal)  # fmt: skip
    # In the corridor, uav1 ahead flying the same way (to x = 1): it follows.
    same_way = rule(scenario, goal=(0.8, 4.5))
    ahead = vehicle('uav1', 7.0, Y, -1.0)
    target = same_way.target(np.array([10.5, Y]), scenario.goal, (ahead,))
    np.testing.assert_array_equal(target, scenario.goal)


def test_through_the_stretch_before_the_other_gets_there_it_goes_on():
    scenario = corridor()
    position = np.array([X0 + 0.6, Y])  # nearly out of the corridor's west end
    # uav1 (to x = 13 through the corridor) 5 m from its west end: it goes on.
    gw = rule(scenario)
    target = gw.target(position, scenario.goal, (vehicle('uav1', 0.6, 5.2, 1.0),))
    np.testing.assert_array_equal(target, scenario.goal)
    assert gw.yielding_to == ()
    # uav1 1.5 m from the end: a conflict.
    gw = rule(scenario)
    target = gw.target(position, scenario.goal, (vehicle('uav1', X0 - 1.5, Y, 1.0),))
    assert gw.yielding_to == ('uav1',)
    assert not np.array_equal(target, scenario.goal)


def test_a_vehicle_it_does_not_give_way_to_is_no_conflict():
    scenario = corridor()
    gw = GiveWay(scenario, {})  # uav1 gives way to it
    target = gw.target(np.array([10.5, Y]), scenario.goal, (vehicle('uav1', 3.0, Y, 1.0),))
    np.testing.assert_array_equal(target, scenario.goal)


def test_the_plan_by_the_rules_goes_to_the_retreat_point():
    scenario = corridor()
    gw = rule(scenario)
    position = np.array([10.5, Y])
    other = vehicle('uav1', 3.0, Y, 1.0)
    result, target = plan_by_the_rules(scenario, 'hybrid', position, (other,), frozenset(), gw)
    assert gw.yielding_to == ('uav1',)
    assert result.success
    np.testing.assert_allclose(result.waypoints[0], position)
    assert np.hypot(*(result.waypoints[-1] - target)) <= SETTINGS.goal_tolerance + 1e-9
    # Without the rule, the plan goes to the goal.
    result, target = plan_by_the_rules(scenario, 'hybrid', position, (other,), frozenset(), None)
    np.testing.assert_array_equal(target, scenario.goal)
