"""The field of section II against hand-computed values and its own potential."""

import dataclasses
import math

import numpy as np
import pytest

from apf_planner.field import (
    FieldParams,
    LocalField,
    PotentialField,
    circle_points,
    field_from_scenario,
    polyline_points,
)
from apf_world.scenario import paper_scenario, parse_scenario


def one_point_field(gain: float = 2.0, robot_radius: float = 0.0) -> PotentialField:
    """A field whose only obstacle is a tiny circle: its 8 points sit within 1e-6 m."""
    scenario = parse_scenario(
        {
            'field': {'size': [14.0, 6.0]},
            'start': [1.0, 1.0],
            'goal': [12.0, 3.0],
            'obstacles': [
                {'circle': {'center': [5.0, 3.0], 'radius': 1e-6}, 'repulsive_gain': gain}
            ],
        }
    )
    params = FieldParams(attractive_gain=0.8, attractive_threshold=1.0, robot_radius=robot_radius)
    return PotentialField(scenario, params)


def test_repulsion_of_one_point_matches_hand_value():
    fld = one_point_field(gain=2.0)
    x = np.array([5.3, 3.4])  # 0.5 m from the point: on the influence edge
    x_in = np.array([5.24, 3.32])  # 0.4 m away
    # -RFC (x0 - x)/|x0 - x|^3 = RFC (x - x0)/r^3 from 8 coincident points
    expected = 8 * 2.0 * np.array([0.24, 0.32]) / 0.4**3
    np.testing.assert_allclose(fld.repulsive_force(x_in)[0], expected, rtol=1e-4)
    assert np.all(fld.repulsive_force(np.array([5.31, 3.4]))[0] == 0.0)  # beyond d0
    assert np.linalg.norm(fld.repulsive_force(x)[0]) > 0.0  # d0 itself is within


def test_repulsion_with_a_robot_radius_matches_hand_value():
    fld = one_point_field(gain=2.0, robot_radius=0.3)
    # 0.7 m from the point: 0.4 m from the robot's surface, within d0 = 0.5 m.
    # -RFC (x0 - x) / (|x0 - x| s^2), s = |x0 - x| - R, from 8 coincident points
    x = np.array([5.42, 3.56])
    expected = 8 * 2.0 * np.array([0.42, 0.56]) / (0.7 * 0.4**2)
    np.testing.assert_allclose(fld.repulsive_force(x)[0], expected, rtol=1e-4)
    # Its potential: RFC (1/s - 1/d0) per point.
    u_rep = fld.potential(x)[0] - fld.potential(x, ~fld.no_neglect())[0]
    assert u_rep == pytest.approx(8 * 2.0 * (1 / 0.4 - 1 / 0.5), rel=1e-4)
    # The influence reaches d0 + R = 0.8 m from the point (the point robot's: 0.5 m).
    assert np.linalg.norm(fld.repulsive_force(np.array([5.48, 3.64]))[0]) > 0.0  # 0.8 m
    assert np.all(fld.repulsive_force(np.array([5.49, 3.64]))[0] == 0.0)  # beyond
    assert np.all(one_point_field(gain=2.0).repulsive_force(x)[0] == 0.0)


def test_attraction_quadratic_then_bounded():
    fld = one_point_field()
    near = np.array([11.7, 3.4])  # 0.5 m from the goal (12, 3): AFC (x_d - x)
    np.testing.assert_allclose(fld.attractive_force(near)[0], [0.8 * 0.3, 0.8 * -0.4])
    far = np.array([2.0, 3.0])  # 10 m away: AFC d_t toward the goal
    np.testing.assert_allclose(fld.attractive_force(far)[0], [0.8, 0.0])


def test_neglect_removes_exactly_one_obstacle():
    fld = field_from_scenario(paper_scenario())
    x = np.array([[2.9, 4.6]])  # the robot's surface 0.42 m from center: it acts
    neglected = fld.no_neglect()
    neglected[fld.names.index('center')] = True
    full = fld.repulsive_force(x)
    without = fld.repulsive_force(x, neglected)
    only_center = fld.scenario.with_obstacles(
        tuple(o for o in fld.scenario.obstacles if o.name == 'center')
    )
    # With center alone (plus walls) minus walls alone, the center share is isolated.
    walls_only = field_from_scenario(fld.scenario.with_obstacles(()))
    center_share = field_from_scenario(only_center).repulsive_force(
        x
    ) - walls_only.repulsive_force(x)
    np.testing.assert_allclose(full - without, center_share, atol=1e-9)
    assert np.linalg.norm(center_share) > 1.0  # it does act there


@pytest.mark.parametrize('robot_radius', [0.0, 0.37])
@pytest.mark.parametrize('seed', range(3))
def test_force_is_minus_numerical_gradient(seed, robot_radius):
    scenario = paper_scenario()
    settings = dataclasses.replace(scenario.planner, robot_radius=robot_radius)
    fld = field_from_scenario(dataclasses.replace(scenario, planner=settings))
    assert fld.params.robot_radius == robot_radius
    rng = np.random.default_rng(seed)
    h = 1e-6
    checked = 0
    for x in rng.uniform([0.3, 0.3], [13.7, 5.7], size=(400, 2)):
        # Skip positions within 2h of an influence edge, where the printed force jumps, and
        # those the robot's disc would not fit (its surface within 5 cm of a point).
        s = np.linalg.norm(fld.points - x, axis=1) - robot_radius
        if np.min(np.abs(s - fld.params.influence_distance)) < 1e-4 or s.min() < 0.05:
            continue
        grad = np.array(
            [
                (fld.potential(x + e)[0] - fld.potential(x - e)[0]) / (2 * h)
                for e in (np.array([h, 0.0]), np.array([0.0, h]))
            ]
        )
        np.testing.assert_allclose(fld.force(x)[0], -grad, rtol=1e-4, atol=1e-5)
        checked += 1
    assert checked > (300 if robot_radius == 0.0 else 150)


def test_points_are_equidistant():
    pts = circle_points(np.array([0.0, 0.0]), 1.0, 0.2)
    gaps = np.linalg.norm(np.diff(np.vstack([pts, pts[:1]]), axis=0), axis=1)
    assert gaps.max() <= 0.2 + 1e-9 and gaps.max() - gaps.min() < 1e-9
    square = polyline_points(np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]]), 0.2)
    assert len(square) == 20
    gaps = np.linalg.norm(np.diff(np.vstack([square, square[:1]]), axis=0), axis=1)
    np.testing.assert_allclose(gaps, 0.2)


def test_walls_are_sampled_all_round():
    fld = field_from_scenario(paper_scenario())
    walls = fld.points[fld.owner >= fld.n_obstacles]
    assert len(walls) == math.ceil(14 / 0.2) * 2 + math.ceil(6 / 0.2) * 2
    on_edge = (
        np.isclose(walls[:, 0], 0)
        | np.isclose(walls[:, 0], 14)
        | np.isclose(walls[:, 1], 0)
        | np.isclose(walls[:, 1], 6)
    )
    assert on_edge.all()


@pytest.mark.parametrize('robot_radius', [0.0, 0.37])
def test_local_field_equals_full_field(robot_radius):
    scenario = paper_scenario()
    settings = dataclasses.replace(scenario.planner, robot_radius=robot_radius)
    fld = field_from_scenario(dataclasses.replace(scenario, planner=settings))
    local = LocalField(fld, reach=0.7)
    rng = np.random.default_rng(3)
    for x in rng.uniform([0.5, 0.5], [13.5, 5.5], size=(50, 2)):
        X = x + rng.uniform(-0.5, 0.5, size=(2, 2))
        np.testing.assert_allclose(local.force(x, X), fld.force(X), rtol=1e-9, atol=1e-9)
        np.testing.assert_allclose(local.potential(x, X), fld.potential(X), rtol=1e-9)
