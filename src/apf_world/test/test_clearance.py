"""Exact clearance of segments: hand values, corners, inside, walls."""

import numpy as np
import pytest

from apf_world.clearance import path_clearance, segment_clearance, source_clearances
from apf_world.scenario import parse_scenario


def scenario(obstacles):
    return parse_scenario(
        {'field': {'size': [14.0, 6.0]}, 'start': [1, 1], 'goal': [13, 1], 'obstacles': obstacles}
    )


def box(x0, y0, x1, y1):
    return {'polygon': [[x0, y0], [x1, y0], [x1, y1], [x0, y1]]}


def test_segment_clearance_matches_hand_values():
    s = scenario([{'circle': {'center': [5, 3], 'radius': 1.0}}, box(9, 2, 10, 4)])
    # Passing 2 m above the circle's centre: 1 m from it; 1 m above the box; the walls.
    c = source_clearances(s, np.array([[2.0, 5.0]]), np.array([[12.0, 5.0]]))[0]
    np.testing.assert_allclose(c, [1.0, 1.0, 5.0, 2.0, 1.0, 2.0])  # ..., S, E, N, W
    # Crossing the box: zero; wholly inside it: negative.
    assert segment_clearance(s, [8.0, 3.0], [11.0, 3.0])[0] == 0.0
    assert segment_clearance(s, [9.2, 3.0], [9.8, 3.0])[0] == pytest.approx(-0.2)
    # A single point is a zero-length segment.
    assert path_clearance(s, [[2.0, 3.0]])[0] == pytest.approx(2.0)


def test_a_corner_clipped_by_a_millimetre_is_found():
    # The line x + y = 6.002 cuts 1.4 mm deep into the box's corner (3, 3), over 2.8 mm.
    s = scenario([box(3, 3, 4, 4)])
    a, b = np.array([2.0, 4.002]), np.array([4.002, 2.0])
    samples = a + np.linspace(0.0, 1.0, 284)[:, None] * (b - a)  # every 1 cm
    assert s.obstacles[0].signed_distance(samples).min() > 0.0  # sampling misses it
    assert segment_clearance(s, a, b)[0] <= 0.0


def test_a_cap_only_skips_what_is_farther():
    s = scenario([{'circle': {'center': [5, 3], 'radius': 0.5}}, box(11, 1, 12, 2)])
    a, b = np.array([[4.0, 1.0]]), np.array([[6.0, 1.0]])
    exact = source_clearances(s, a, b)[0]
    capped = source_clearances(s, a, b, cap=2.0)[0]
    assert capped[0] == exact[0] == pytest.approx(1.5)  # near: measured
    assert capped[1] == 2.0 < exact[1]  # the box is 5 m away: reads the cap
