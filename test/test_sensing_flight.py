"""Flights on the LiDAR's scans through the cores in lockstep (bench/sensing_cores.py):
told nothing of the world, the vehicle reaches the goal without touching the true world
(judged on its track, not by the simulator), finds a closed corridor's end and leaves it,
flies the same track to the bit when flown twice, and the known world's flight is what
it was."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

from apf_world.scenario import parse_scenario

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / 'bench'))

import sensing_cores


def box(name, x0, y0, x1, y1):
    return {'name': name, 'polygon': [[x0, y0], [x1, y0], [x1, y1], [x0, y1]]}


def scenario(obstacles, **sensing):
    return parse_scenario(
        {
            'name': 'sensed',
            'field': {'size': [14.0, 6.0]},
            'start': [1.5, 3.0],
            'goal': [12.5, 3.0],
            'obstacles': obstacles,
            'planner': {'robot_radius': 0.37},
            'sensing': {'mode': 'lidar', **sensing},
        }
    )


PILLARS = [
    {'name': 'p1', 'circle': {'center': [5.0, 3.0], 'radius': 0.8}},
    box('b1', 8.0, 0.0, 8.6, 2.4),
    box('b2', 9.5, 3.6, 10.1, 6.0),
]
CORRIDOR = [  # open towards the start, closed at its far end before the goal
    box('north', 3.0, 3.8, 11.2, 4.0),
    box('south', 3.0, 2.0, 11.2, 2.2),
    box('end', 11.0, 2.0, 11.2, 4.0),
]


def in_corridor(track):
    """The track's points well inside the corridor."""
    return (track[:, 0] > 4.0) & (track[:, 0] < 11.0) & (np.abs(track[:, 1] - 3.0) < 0.8)


@pytest.fixture(scope='module')
def pillars():
    return scenario(PILLARS, noise=0.02, dropout=0.05, seed=3)


def test_a_field_flown_on_the_scans_reaches_the_goal_clear_of_the_true_world(pillars):
    flight = sensing_cores.fly(pillars, max_time=60.0)
    assert flight.reached_at is not None and flight.contact is None
    assert flight.clearance > 0.0  # the track itself, against the true obstacles
    assert flight.plans > 1
    quality = sensing_cores.quality(pillars, flight)
    assert quality.coverage > 0.5 and quality.error < 0.02


def test_it_flies_the_same_track_to_the_bit_twice(pillars):
    a = sensing_cores.fly(pillars, max_time=8.0)
    b = sensing_cores.fly(pillars, max_time=8.0)
    np.testing.assert_array_equal(a.track, b.track)
    np.testing.assert_array_equal(a.grid.log_odds, b.grid.log_odds)
    assert a.plans == b.plans


def test_a_closed_corridor_is_found_and_left():
    corridor = scenario(CORRIDOR, range=4.0)
    flight = sensing_cores.fly(corridor, max_time=120.0)
    assert flight.reached_at is not None and not flight.collided
    assert in_corridor(flight.track).any()  # it went in: nothing told it the end was closed
    assert flight.blocked >= 1  # a scan found the plan blocked
    known = sensing_cores.fly(corridor, sensed=False, max_time=120.0)
    assert known.reached_at is not None
    assert not in_corridor(known.track).any()  # knowing the world it never enters
    assert flight.length > known.length
