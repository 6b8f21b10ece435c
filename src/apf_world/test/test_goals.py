"""goal_pose's rule (apf_world.goals): frame map spelled exactly, finite, in the field, room
for the robot clear of the still obstacles; one line for every refusal."""

import math
from dataclasses import replace

import numpy as np
import pytest

from apf_world.goals import GOAL_FRAME, goal_refusal
from apf_world.scenario import Obstacle, paper_scenario

SCENARIO = paper_scenario()  # field 14 x 6, obstacle 'left' at (2.97, 2.97), robot 0.37 m
FREE = (10.0, 3.0)


@pytest.mark.parametrize(
    ('frame', 'expected'),
    [
        ('', 'no frame'),
        ('map ', "'map '"),
        (' map', "' map'"),
        ('MAP', "'MAP'"),
        ('/map', "'/map'"),
        ('uav2/map', "'uav2/map'"),
        ('base_link', "'base_link'"),
        ('uav1/base_link', "'uav1/base_link'"),
        ('odom', "'odom'"),
        ('map\x00', "'map\\x00'"),
        ('map\n', "'map\\n'"),
        ('../../etc/passwd', "'../../etc/passwd'"),
        ('m' * 100_000, "'" + 'm' * 40 + "...'"),
    ],
)
def test_a_goal_in_another_frame_is_refused_in_one_line(frame, expected):
    reason = goal_refusal(frame, *FREE, SCENARIO)
    assert reason is not None and expected in reason
    assert '\n' not in reason and '\x00' not in reason and len(reason) < 200
    assert goal_refusal(frame, *FREE, None) == reason  # without a scenario: the same


@pytest.mark.parametrize(
    ('x', 'y', 'expected'),
    [
        (math.nan, 3.0, 'not finite'),
        (3.0, math.inf, 'not finite'),
        (-math.inf, 3.0, 'not finite'),
        (1.7976931348623157e308, 3.0, 'outside the field'),
        (-1e-300, 3.0, 'outside the field'),
        (14.0, 3.0, 'outside the field'),
        (5e-324, 5e-324, 'wall_south'),  # the smallest double: in the field, at a wall
        (2.97, 2.97, 'inside left'),
        (0.2, 3.0, 'wall'),  # inside the field, closer to the west wall than the robot
    ],
)
def test_a_goal_off_the_map_is_refused(x, y, expected):
    reason = goal_refusal(GOAL_FRAME, x, y, SCENARIO)
    assert reason is not None and expected in reason, reason


def test_a_goal_in_map_with_room_is_taken_and_without_a_scenario_any_finite_one():
    assert goal_refusal('map', *FREE, SCENARIO) is None
    assert goal_refusal('map', 1e9, -1e9, None) is None
    assert 'not finite' in goal_refusal('map', math.nan, 0.0, None)


def test_a_moving_obstacle_or_a_vehicle_does_not_refuse_a_goal():
    """They move on: the planner plans around them, and all three readers agree."""
    mover = Obstacle('mover', 1.0, center=np.array(FREE), radius=0.5, velocity=np.array([0.1, 0]))
    vehicle = Obstacle('uav2', 1.0, center=np.array(FREE), radius=0.3, vehicle=True)
    still = Obstacle('post', 1.0, center=np.array(FREE), radius=0.5)
    for obstacle, taken in ((mover, True), (vehicle, True), (still, False)):
        scenario = replace(SCENARIO, obstacles=(obstacle,))
        assert (goal_refusal('map', *FREE, scenario) is None) is taken, obstacle.name
