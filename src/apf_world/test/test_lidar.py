"""The simulated LiDAR against analytic distances: circles, polygons, walls, occupancy
cells (the exact traversal against a brute-force march), moving obstacles at the scan's
time, the plane above the obstacles, and the seeded noise and dropouts."""

import math

import numpy as np
import pytest

from apf_world.lidar import (
    LidarSettings,
    ray_circles,
    ray_grid,
    ray_segments,
    scan_world,
    true_ranges,
)
from apf_world.occupancy import OccupancyMap
from apf_world.scenario import parse_scenario
from apf_world.world import World

RADIUS = 0.3


def world(obstacles=(), size=(10.0, 6.0), **keys):
    raw = {
        'name': 'lidar',
        'field': {'size': list(size)},
        'start': [1.0, 1.0],
        'goal': [9.0, 5.0],
        'obstacles': list(obstacles),
    }
    raw.update(keys)
    return World(parse_scenario(raw), RADIUS)


def unit(angle):
    return np.array([[math.cos(angle), math.sin(angle)]])


def test_a_circle_is_hit_at_its_near_side_and_missed_beside_it():
    centres, radii = np.array([[5.0, 3.0]]), np.array([0.5])
    d = ray_circles(np.array([1.0, 3.0]), np.vstack([unit(0.0), unit(math.pi)]), centres, radii)
    assert d[0] == pytest.approx(3.5, abs=1e-12)
    assert d[1] == math.inf
    # a beam at angle a from the centre's bearing meets the circle at distance
    # D cos a - sqrt(r^2 - D^2 sin^2 a)
    a = 0.1
    expected = 4.0 * math.cos(a) - math.sqrt(0.25 - 16.0 * math.sin(a) ** 2)
    assert ray_circles(np.array([1.0, 3.0]), unit(a), centres, radii)[0] == pytest.approx(expected)
    assert ray_circles(np.array([1.0, 3.0]), unit(0.2), centres, radii)[0] == math.inf
    assert ray_circles(np.array([5.1, 3.0]), unit(0.0), centres, radii)[0] == 0.0  # inside


def test_segments_are_hit_where_the_beam_crosses_them():
    wall = np.array([[4.0, 0.0, 4.0, 6.0]])
    origin = np.array([1.0, 3.0])
    for a in (0.0, 0.5, -0.7):  # tan(0.7) * 3 < 3: within the segment
        d = ray_segments(origin, unit(a), wall)[0]
        assert d == pytest.approx(3.0 / math.cos(a))
    assert ray_segments(origin, unit(math.pi), wall)[0] == math.inf
    assert ray_segments(origin, unit(math.pi / 2), wall)[0] == math.inf  # parallel


def test_the_walls_of_the_field_bound_every_beam():
    w = world()
    angles = np.linspace(-math.pi, math.pi, 37)[:-1]
    directions = np.column_stack([np.cos(angles), np.sin(angles)])
    d = true_ranges(w, (2.0, 3.0, 1.0), directions, 100.0, 0.0)
    # analytic: the distance to the rectangle [0, 10] x [0, 6] from inside
    with np.errstate(divide='ignore'):
        dx, dy = directions[:, 0], directions[:, 1]
        tx = np.where(dx > 0, (10.0 - 2.0) / dx, -2.0 / dx)
        ty = np.where(dy > 0, 3.0 / dy, -3.0 / dy)
    np.testing.assert_allclose(d, np.minimum(np.abs(tx), np.abs(ty)), rtol=1e-12)
    near = true_ranges(w, (2.0, 3.0, 1.0), directions, 2.5, 0.0)
    assert np.all(np.isinf(near[d > 2.5])) and np.all(near[d <= 2.5] == d[d <= 2.5])


def test_a_polygon_and_a_circle_nearest_first():
    w = world(
        [
            {'name': 'pillar', 'circle': {'center': [6.0, 3.0], 'radius': 0.5}},
            {'name': 'block', 'polygon': [[3.0, 2.5], [4.0, 2.5], [4.0, 3.5], [3.0, 3.5]]},
        ]
    )
    d = true_ranges(w, (1.0, 3.0, 1.0), np.vstack([unit(0.0), unit(0.4)]), 20.0, 0.0)
    assert d[0] == pytest.approx(2.0)  # the block's west face hides the pillar
    # at 0.4 rad the beam passes above the block (y at x = 3 is 3.85): the north wall
    assert d[1] == pytest.approx(3.0 / math.sin(0.4))


def test_a_moving_obstacle_is_where_it_is_at_the_scan_time():
    drifter = {'circle': {'center': [5.0, 3.0], 'radius': 0.5}, 'velocity': [1.0, 0.0]}
    w = world([drifter])
    beam = unit(0.0)
    assert true_ranges(w, (1.0, 3.0, 1.0), beam, 20.0, 0.0)[0] == pytest.approx(3.5)
    assert true_ranges(w, (1.0, 3.0, 1.0), beam, 20.0, 2.0)[0] == pytest.approx(5.5)
    w.advance(1.0)  # the world moved on: a scan at its own time, and one later
    assert true_ranges(w, (1.0, 3.0, 1.0), beam, 20.0, 1.0)[0] == pytest.approx(4.5)
    assert true_ranges(w, (1.0, 3.0, 1.0), beam, 20.0, 1.5)[0] == pytest.approx(5.0)


def test_a_scan_plane_above_the_obstacles_sees_the_walls_only():
    w = world([{'name': 'pillar', 'circle': {'center': [5.0, 3.0], 'radius': 0.5}}])
    assert true_ranges(w, (1.0, 3.0, 1.0), unit(0.0), 20.0, 0.0)[0] == pytest.approx(3.5)
    above = w.height + 0.1
    assert true_ranges(w, (1.0, 3.0, above), unit(0.0), 20.0, 0.0)[0] == pytest.approx(9.0)


def march(origin, direction, blocked, resolution, grid_origin, max_range, step=1e-4):
    """Brute force: the first sample along the beam inside a blocked cell."""
    t = np.arange(0.0, max_range, step)
    p = origin + t[:, None] * direction
    col = np.floor((p[:, 0] - grid_origin[0]) / resolution).astype(int)
    row = np.floor((p[:, 1] - grid_origin[1]) / resolution).astype(int)
    inside = (col >= 0) & (col < blocked.shape[1]) & (row >= 0) & (row < blocked.shape[0])
    hit = np.zeros(len(t), dtype=bool)
    hit[inside] = blocked[row[inside], col[inside]]
    return t[np.argmax(hit)] if hit.any() else math.inf


def test_the_grid_traversal_is_exact_against_a_fine_march():
    rng = np.random.default_rng(3)
    blocked = rng.random((30, 40)) < 0.08
    origin, resolution = (-1.0, 0.5), 0.1
    angles = rng.uniform(-math.pi, math.pi, 60)
    directions = np.column_stack([np.cos(angles), np.sin(angles)])
    for start in ((1.03, 2.01), (-1.5, 1.7), (3.5, 4.0)):  # inside, west of, north-east of
        s = np.array(start)
        d = ray_grid(s, directions, blocked, resolution, origin, 6.0)
        for k in range(len(directions)):
            brute = march(s, directions[k], blocked, resolution, origin, 6.0)
            if math.isinf(brute):
                assert math.isinf(d[k]) or d[k] > 6.0 - 1e-3
            else:
                assert d[k] == pytest.approx(brute, abs=2e-4)


def test_a_grid_cell_face_is_hit_at_its_exact_distance():
    blocked = np.zeros((10, 10), dtype=bool)
    blocked[:, 7] = True  # the column [0.7, 0.8] in x
    d = ray_grid(np.array([0.25, 0.5]), np.vstack([unit(0.0), unit(0.3)]), blocked, 0.1, (0, 0), 5)
    assert d[0] == pytest.approx(0.45)
    assert d[1] == pytest.approx(0.45 / math.cos(0.3))
    assert ray_grid(np.array([0.75, 0.5]), unit(1.0), blocked, 0.1, (0, 0), 5)[0] == 0.0


def test_a_world_on_a_map_is_scanned_through_its_cells():
    cells = np.zeros((20, 30), dtype=np.int8)
    cells[:, 20] = 100
    occupancy = OccupancyMap(cells, 0.1, (0.0, 0.0))
    scenario = parse_scenario(
        {'name': 'm', 'field': {'size': [3.0, 2.0]}, 'start': [0.5, 1.0], 'goal': [1.5, 1.0]}
    ).with_map(occupancy)
    beams = np.vstack([unit(0.0), unit(math.pi)])
    d = true_ranges(World(scenario, RADIUS), (0.5, 1.0, 1.0), beams, 8.0, 0.0)
    assert d[0] == pytest.approx(1.5)
    assert d[1] == pytest.approx(0.5)  # the map's west edge is the field's wall


def test_the_noise_and_dropouts_are_seeded_by_the_scan_time():
    w = world()
    settings = LidarSettings(beams=2000, noise=0.05, dropout=0.1, seed=7)
    exact = LidarSettings(beams=2000, noise=0.0, dropout=0.0)
    truth = scan_world(w, exact, (5.0, 3.0, 1.0), 0.0, 1.0).ranges
    a = scan_world(w, settings, (5.0, 3.0, 1.0), 0.0, 1.0).ranges
    b = scan_world(w, settings, (5.0, 3.0, 1.0), 0.0, 1.0).ranges
    np.testing.assert_array_equal(a, b)  # the same time: the same scan, bit for bit
    c = scan_world(w, settings, (5.0, 3.0, 1.0), 0.0, 1.1).ranges
    assert not np.array_equal(np.isnan(a), np.isnan(c))
    dropped = np.isnan(a)
    assert 0.07 < dropped.mean() < 0.13
    error = a[~dropped] - truth[~dropped]
    assert abs(error.mean()) < 0.01 and 0.04 < error.std() < 0.06
    reseeded = LidarSettings(beams=2000, noise=0.05, dropout=0.1, seed=8)
    other = scan_world(w, reseeded, (5.0, 3.0, 1.0), 0.0, 1.0)
    assert not np.array_equal(np.isnan(other.ranges), dropped)


def test_the_beams_turn_with_the_heading_and_land_on_the_surfaces():
    w = world([{'name': 'pillar', 'circle': {'center': [5.0, 3.0], 'radius': 0.5}}])
    settings = LidarSettings(beams=90, noise=0.0, range_max=20.0)
    scan = scan_world(w, settings, (2.0, 3.0, 1.0), math.pi / 2, 0.0)
    assert len(scan.angles) == 90
    assert scan.angles[1] - scan.angles[0] == pytest.approx(2 * math.pi / 90)
    ends = scan.endpoints()
    on_pillar = np.abs(np.hypot(ends[:, 0] - 5.0, ends[:, 1] - 3.0) - 0.5) < 1e-9
    on_wall = (
        (np.abs(ends[:, 0]) < 1e-9) | (np.abs(ends[:, 0] - 10) < 1e-9)
        | (np.abs(ends[:, 1]) < 1e-9) | (np.abs(ends[:, 1] - 6) < 1e-9)
    )  # fmt: skip
    assert np.all(on_pillar | on_wall) and on_pillar.sum() >= 3
    # the beam along the heading (+y) meets the north wall 3 m away
    ahead = int(np.argmin(np.abs(scan.angles)))
    assert scan.ranges[ahead] == pytest.approx(3.0)


def test_a_partial_field_of_view_spans_it_end_to_end():
    s = LidarSettings(beams=5, field_of_view=math.pi)
    np.testing.assert_allclose(s.angles, [-math.pi / 2, -math.pi / 4, 0, math.pi / 4, math.pi / 2])


def test_the_heading_is_the_zxy_yaw_of_the_orientation():
    from apf_world.lidar import heading
    from quad_model.rotation import euler_zxy, quaternion_from_euler_zxy, rotation_from_quaternion

    for roll, pitch, yaw in ((0.0, 0.0, 1.2), (0.1, -0.2, -2.5), (-0.3, 0.25, 3.0)):
        q = quaternion_from_euler_zxy(roll, pitch, yaw)
        assert heading(*q) == pytest.approx(yaw, abs=1e-12)
        assert heading(*q) == pytest.approx(euler_zxy(rotation_from_quaternion(q))[2], abs=1e-12)
