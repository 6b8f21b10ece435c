"""Moving obstacles with the real nodes, in lockstep: an obstacle crossing the straight
line at 0.4 m/s, one driving at a hovering vehicle, one head-on. Each flight ends at the
goal without a collision; where the reactive layer acted, its evasive actions are in the
report; the head-on flight, with its evasive actions, flown twice, is the same to the bit.
"""

from __future__ import annotations

import numpy as np
import pytest
from ros_helpers import scenario_path
from test_system_determinism import read_bag

from apf_mission.mission import MissionConfig, format_report, run_mission
from apf_mission.mission_core import GoalCriteria, Limits, Outcome

pytestmark = pytest.mark.ros


def fly(name: str, bag, hold_time: float = 1.0):
    result = run_mission(
        MissionConfig(
            scenario_path=scenario_path(name),
            bag=bag,
            quiet=True,
            plots=False,
            criteria=GoalCriteria(hold_time=hold_time),
            limits=Limits(sim_time=120.0, wall_time=240.0),
        )
    )
    text = format_report(result)
    assert result.outcome is Outcome.REACHED, text
    analysis = result.analysis
    assert analysis is not None and analysis['collided'] is False, text
    (approach,) = analysis['moving_obstacles']
    assert approach['closest_approach_m'] > 0.0, text
    return result, text


def test_an_obstacle_crossing_the_line_is_planned_around(tmp_path):
    result, text = fly('crossing', tmp_path / 'crossing.mcap')
    approach = result.analysis['moving_obstacles'][0]
    assert approach['obstacle'] == 'crosser' and 'closest approach' in text
    # The straight line would have met it; the flight kept more than the robot's size.
    assert approach['closest_approach_m'] > 0.3, text
    assert len(result.plans) > 1  # replanned as it moved


def test_an_obstacle_driving_at_a_hovering_vehicle_is_dodged(tmp_path):
    # The goal is 0.2 m from the start: the vehicle hovers there while 'charger' comes at
    # it from the north at 0.5 m/s, passes, bounces off the south wall and comes again.
    result, text = fly('hovering', tmp_path / 'hovering.mcap', hold_time=3.0)
    actions = result.analysis['evasive_actions']
    starts = [a for a in actions if a['kind'] == 'evasion_start']
    assert starts and starts[0]['obstacle'] == 'charger', text
    assert 'evasive actions' in text and 'start evading charger' in text
    # The first pass comes within the first few seconds, while the vehicle hovers; back
    # from the south wall, it is dodged again.
    assert starts[0]['stamp'] < 4.0
    assert any(a['stamp'] > 10.0 for a in starts), text


def test_a_head_on_mover_is_side_stepped_and_the_flight_repeats_to_the_bit(tmp_path):
    first, text = fly('head_on', tmp_path / 'first.mcap')
    assert any(a['kind'] == 'evasion_start' for a in first.analysis['evasive_actions']), text
    assert 'start evading oncoming' in text
    again, _ = fly('head_on', tmp_path / 'again.mcap')
    a, b = read_bag(first.bag), read_bag(again.bag)
    common = sorted(set(a['odom']) & set(b['odom']))
    assert common[0] == 0 and len(common) >= 0.95 * min(len(a['odom']), len(b['odom']))
    difference = max(np.linalg.norm(a['odom'][t] - b['odom'][t]) for t in common)
    assert difference <= 1e-9, f'largest difference {difference:.3g} m'
    assert first.analysis['evasive_actions'] == again.analysis['evasive_actions']
