"""The map built in flight: the inverse sensor model on scans of a simple world, its
coverage and error against the truth, unknown cells planned free or occupied, the clamp
that lets a cell clear when what was there moves away, and the map planned on."""

import math

import numpy as np
import pytest

from apf_planner.mapping import (
    LogOddsGrid,
    MappingSettings,
    map_quality,
    truth_clearance,
)
from apf_planner.planner import plan
from apf_world.lidar import LidarSettings, Scan, scan_world
from apf_world.occupancy import FREE, OCCUPIED, UNKNOWN
from apf_world.scenario import parse_scenario
from apf_world.world import World

SCENARIO = parse_scenario(
    {
        'name': 'mapped',
        'field': {'size': [10.0, 6.0]},
        'start': [1.0, 3.0],
        'goal': [9.0, 3.0],
        'obstacles': [
            {'name': 'pillar', 'circle': {'center': [5.0, 3.0], 'radius': 0.8}},
            {'name': 'block', 'polygon': [[2.5, 0.5], [3.5, 0.5], [3.5, 1.5], [2.5, 1.5]]},
        ],
        'planner': {'robot_radius': 0.35},
    }
)
LIDAR = LidarSettings(beams=360, range_max=8.0, noise=0.01, seed=1)


def mapped(positions, lidar=LIDAR, settings=None):
    world = World(SCENARIO, 0.3)
    grid = LogOddsGrid(SCENARIO.field_bounds, settings, vehicle_radius=0.3)
    for k, (x, y) in enumerate(positions):
        grid.update(scan_world(world, lidar, (x, y, 1.0), 0.0, 0.1 * k))
    return grid


def test_one_scan_maps_what_the_sensor_sees_and_no_more():
    grid = mapped([(1.0, 3.0)])
    cells = grid.cells()
    # the pillar's west face (x = 4.2 on the row of y = 3) seen: one of the cells beside it
    # occupied (the return's noise puts it either side)
    assert OCCUPIED in cells[30, 41:43]
    # between the vehicle and the pillar: free; behind the pillar: unknown (its shadow)
    assert np.all(cells[30, 11:41] == FREE)
    assert cells[30, 70] == UNKNOWN
    quality = map_quality(grid, truth_clearance(SCENARIO, grid))
    assert 0.3 < quality.coverage < 0.95
    assert quality.false_free < 0.005 and quality.false_occupied < 0.05  # grazed corners


def test_a_tour_covers_the_field_and_agrees_with_the_truth():
    tour = [(1.0, 3.0), (2.0, 5.0), (5.0, 5.2), (8.0, 5.0), (9.0, 3.0), (8.0, 1.0), (5.0, 0.8)]
    grid = mapped(tour)
    quality = map_quality(grid, truth_clearance(SCENARIO, grid))
    assert quality.coverage > 0.97
    assert quality.false_occupied < 0.03 and quality.false_free < 0.01
    occupancy = grid.occupancy()
    # the built map's clearance of a point beside the pillar is the true one, to a cell
    d = float(occupancy.clearance([5.0, 4.5])[0])
    assert d == pytest.approx(0.7, abs=grid.settings.resolution * 1.5)


def test_unknown_cells_are_planned_as_the_setting_says():
    optimistic = mapped([(1.0, 3.0)]).occupancy()
    careful = mapped([(1.0, 3.0)], settings=MappingSettings(unknown_is_free=False)).occupancy()
    behind = (7.0, 3.0)  # in the pillar's shadow
    assert optimistic.is_free(*behind) and not careful.is_free(*behind)
    assert optimistic.is_free(2.0, 3.0) and careful.is_free(2.0, 3.0)


def test_dropped_beams_see_nothing_and_no_return_sees_free_to_the_range():
    grid = LogOddsGrid((0.0, 0.0, 10.0, 6.0), vehicle_radius=0.0)
    angles = np.array([0.0, math.pi / 2])
    scan = Scan(0.0, np.array([1.05, 1.05]), 0.0, angles, np.array([np.inf, np.nan]), 3.0)
    grid.update(scan)
    cells = grid.cells()
    assert np.all(cells[10, 10:40] == FREE)  # along +x up to 3 m
    assert np.all(cells[10, 41:] == UNKNOWN)
    assert np.all(cells[12:, 10] == UNKNOWN)  # the dropped beam along +y


def test_a_cell_clears_once_what_was_there_moved_away():
    grid = LogOddsGrid((0.0, 0.0, 10.0, 6.0), vehicle_radius=0.0)
    here = np.array([1.05, 3.05])
    angles = np.array([0.0])
    for k in range(20):  # something 2 m ahead for two seconds: the log-odds at the clamp
        grid.update(Scan(0.1 * k, here, 0.0, angles, np.array([2.0]), 8.0))
    assert grid.cells()[30, 30] == OCCUPIED
    assert grid.log_odds[30, 30] == grid.settings.clamp_high
    scans = 0
    while grid.cells()[30, 30] != FREE:
        grid.update(Scan(2.0 + 0.1 * scans, here, 0.0, angles, np.array([np.inf]), 8.0))
        scans += 1
    s = grid.settings
    assert scans == math.ceil((s.clamp_high - s.free_up_to) / -s.miss)


def test_the_map_built_is_planned_on():
    tour = [(1.0, 3.0), (5.0, 5.2), (9.0, 3.0), (5.0, 0.8)]
    grid = mapped(tour)
    sensed = SCENARIO.with_obstacles(()).with_map(grid.occupancy())
    result = plan(sensed)
    assert result.success
    truth = [float(o.signed_distance(result.waypoints).min()) for o in SCENARIO.obstacles]
    assert min(truth) > SCENARIO.planner.robot_radius - grid.settings.resolution


def test_a_grid_beyond_the_budget_is_refused():
    with pytest.raises(ValueError, match='more than'):
        LogOddsGrid((0.0, 0.0, 1000.0, 1000.0), MappingSettings(resolution=0.1))
