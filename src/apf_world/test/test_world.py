"""World: obstacles extruded vertically, walls, ground, moving obstacles, collisions."""

import numpy as np
import pytest

from apf_world.scenario import parse_scenario
from apf_world.world import GROUND, OBSTACLE, WALL, World

RADIUS = 0.3

SCENARIO = parse_scenario(
    {
        'name': 'test',
        'field': {'size': [10.0, 6.0]},
        'start': [1.0, 1.0],
        'goal': [9.0, 5.0],
        'altitude': 1.0,
        'obstacles': [
            {'name': 'pillar', 'circle': {'center': [4.0, 3.0], 'radius': 0.5}},
            {'name': 'block', 'polygon': [[6.0, 1.0], [7.0, 1.0], [7.0, 2.0], [6.0, 2.0]]},
            {
                'name': 'drifter',
                'circle': {'center': [8.0, 4.0], 'radius': 0.4},
                'velocity': [1.0, 0.5],
            },
        ],
    }
)


def _world():
    return World(SCENARIO, RADIUS)


def test_free_space_has_no_contact():
    assert _world().contact([1.0, 1.0, 1.0]) is None


@pytest.mark.parametrize(
    ('position', 'kind', 'name'),
    [
        ([4.0 + 0.5 + RADIUS - 0.01, 3.0, 1.0], OBSTACLE, 'pillar'),
        ([6.5, 2.0 + RADIUS - 0.01, 1.0], OBSTACLE, 'block'),
        ([6.5, 1.5, 1.0], OBSTACLE, 'block'),  # inside the polygon
        ([7.2, 2.2, 1.0], OBSTACLE, 'block'),  # near a corner: 0.28 m away
        ([4.0, 3.0, 3.0 + RADIUS - 0.01], OBSTACLE, 'pillar'),  # just above the top (z = 3)
        ([8.0, 4.0, 1.0], OBSTACLE, 'drifter'),
        ([RADIUS - 0.01, 3.0, 1.0], WALL, 'wall_west'),
        ([10.0 - RADIUS + 0.01, 3.0, 1.0], WALL, 'wall_east'),
        ([5.0, RADIUS - 0.01, 1.0], WALL, 'wall_south'),
        ([5.0, 6.0 - RADIUS + 0.01, 1.0], WALL, 'wall_north'),
        ([5.0, 3.0, RADIUS - 0.01], GROUND, 'ground'),
    ],
)
def test_each_kind_of_obstacle_is_detected(position, kind, name):
    contact = _world().contact(position, time=2.5)
    assert contact is not None
    assert (contact.kind, contact.name) == (kind, name)
    status = contact.to_status()
    assert status['collided'] is True
    assert status['time'] == 2.5
    assert status['position'] == position


@pytest.mark.parametrize(
    'position',
    [
        [4.0 + 0.5 + RADIUS + 0.01, 3.0, 1.0],
        [6.5, 2.0 + RADIUS + 0.01, 1.0],
        [7.22, 2.22, 1.0],  # 0.311 m from the corner
        [4.0, 3.0, 3.0 + RADIUS + 0.01],  # flies over the pillar
        [5.0, 3.0, RADIUS + 0.01],
    ],
)
def test_near_misses_are_not_contacts(position):
    assert _world().contact(position) is None


def test_plain_float_distance_matches_the_scenario_obstacles():
    world = _world()
    rng = np.random.default_rng(1)
    points = rng.uniform([0.0, 0.0], [10.0, 6.0], size=(200, 2))
    for body, obstacle in zip(world._bodies, SCENARIO.obstacles, strict=True):
        expected = obstacle.signed_distance(points)
        got = [body.signed_distance(x, y) for x, y in points]
        np.testing.assert_allclose(got, expected, atol=1e-12)
    assert world.clearance([1.0, 1.0, 1.0]) == pytest.approx(1.0 - RADIUS)


def test_moving_obstacle_moves_and_bounces_off_the_walls():
    world = _world()
    assert world.has_moving_obstacles
    for _ in range(100):
        world.advance(0.01)
    drifter = world.obstacles[2]
    np.testing.assert_allclose(drifter.center, [9.0, 4.5], atol=1e-9)
    # The right wall is at x = 10: the drifter (radius 0.4) turns back at x = 9.6.
    for _ in range(200):
        world.advance(0.01)
    drifter = world.obstacles[2]
    assert drifter.velocity[0] < 0.0
    assert drifter.center[0] + drifter.radius <= 10.0 + 0.011
    assert world.obstacles[0] is SCENARIO.obstacles[0]  # static ones stay as they are
    # The collision check follows the obstacle.
    contact = world.contact([*drifter.center, 1.0])
    assert contact is not None and contact.name == 'drifter'
    assert world.contact([8.0, 4.0, 1.0]) is None


def test_a_moving_obstacle_stays_in_the_field_for_long():
    world = _world()
    for _ in range(5000):
        world.advance(0.01)
        x_min, x_max, y_min, y_max = world._bodies[2].extent()
        assert x_min > -0.02 and x_max < 10.02 and y_min > -0.02 and y_max < 6.02


def test_default_obstacle_height_is_twice_the_altitude_plus_one():
    assert _world().height == pytest.approx(3.0)


def test_vehicle_radius_must_be_positive():
    with pytest.raises(ValueError, match='vehicle_radius'):
        World(SCENARIO, 0.0)
