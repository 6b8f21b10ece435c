"""The world's plane geometry: one polygon signed distance in two forms, walls, lengths."""

import numpy as np
import pytest

from apf_world.geometry import (
    polygon_is_simple,
    polygon_signed_distance,
    polygon_signed_distance_xy,
    polyline_length,
)
from apf_world.walls import WALL_NAMES, wall_corners, wall_gaps

L_SHAPE = np.array([[0.0, 0.0], [3.0, 0.0], [3.0, 1.0], [1.0, 1.0], [1.0, 3.0], [0.0, 3.0]])


def test_polyline_length():
    assert polyline_length([[0, 0], [3, 4], [3, 5]]) == pytest.approx(6.0)
    assert polyline_length([[1, 1]]) == 0.0
    assert polyline_length(np.zeros((0, 3))) == 0.0


def test_polygon_signed_distance_known_points():
    points = np.array([[0.5, 0.5], [2.0, 2.0], [4.0, 0.5], [0.5, 2.0]])
    d = polygon_signed_distance(L_SHAPE, points)
    # inside, 0.5 from two edges; outside in the notch, 1 m above the bar's top; 1 m east;
    # inside the upright bar, 0.5 from its sides.
    np.testing.assert_allclose(d, [-0.5, 1.0, 1.0, -0.5])


def test_the_two_forms_of_the_polygon_distance_agree():
    rng = np.random.default_rng(3)
    points = rng.uniform(-1.0, 4.0, size=(500, 2))
    vectorized = polygon_signed_distance(L_SHAPE, points)
    vertices = [tuple(v) for v in L_SHAPE.tolist()]
    scalar = [polygon_signed_distance_xy(vertices, x, y) for x, y in points]
    np.testing.assert_allclose(vectorized, scalar, rtol=0.0, atol=1e-12)
    assert (vectorized < 0).any() and (vectorized > 0).any()


def test_simple_polygons():
    assert polygon_is_simple(L_SHAPE)
    bow_tie = np.array([[0.0, 0.0], [1.0, 1.0], [1.0, 0.0], [0.0, 1.0]])
    assert not polygon_is_simple(bow_tie)
    assert not polygon_is_simple(np.array([[0.0, 0.0], [1.0, 0.0], [2.0, 0.0]]))


def test_walls_are_named_once_in_order_south_east_north_west():
    assert WALL_NAMES == ('wall_south', 'wall_east', 'wall_north', 'wall_west')
    assert wall_gaps(1.0, 2.0, (10.0, 6.0)) == (2.0, 9.0, 4.0, 1.0)
    xs, ys = np.array([1.0, 9.5]), np.array([2.0, 0.5])
    south, east, north, west = wall_gaps(xs, ys, (10.0, 6.0))
    np.testing.assert_allclose(south, [2.0, 0.5])
    np.testing.assert_allclose(east, [9.0, 0.5])
    np.testing.assert_allclose(north, [4.0, 5.5])
    np.testing.assert_allclose(west, [1.0, 9.5])
    shifted = wall_gaps(1.0, 2.0, (10.0, 6.0), origin=(-1.0, 1.0))
    assert shifted == (1.0, 8.0, 5.0, 2.0)
    corners = wall_corners((10.0, 6.0))
    # wall k runs from corner k to corner k + 1: the south wall lies on y = 0.
    assert corners[0][1] == corners[1][1] == 0.0
