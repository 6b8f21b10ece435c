"""The ``vehicles:`` form of docs/scenarios.md: parsed, refused naming the key, and the
world as each vehicle sees it."""

import copy

import numpy as np
import pytest

from apf_world.markers import obstacle_markers, obstacles_from_markers
from apf_world.scenario import (
    DEFAULT_VEHICLE_RADIUS,
    ScenarioError,
    load_scenario,
    load_vehicle_scenario,
    paper_scenario,
    parse_scenario,
    vehicle_for_namespace,
)

FLEET = {
    'name': 'swap',
    'field': {'size': [14.0, 6.0]},
    'vehicles': [
        {'name': 'uav1', 'start': [1.0, 1.0], 'goal': [13.0, 5.0]},
        {
            'name': 'uav2',
            'start': [13.0, 5.0],
            'goal': [1.0, 1.0],
            'parameters': {'controller': {'max_speed': 1.0}},
        },
    ],
    'obstacles': [{'name': 'a', 'circle': {'center': [7.0, 3.0], 'radius': 0.8}}],
}


def fleet_edit(index, key, value):
    raw = copy.deepcopy(FLEET)
    raw['vehicles'][index][key] = value
    return raw


def test_a_fleet_lists_its_vehicles_and_the_first_is_the_scenario_start():
    scenario = parse_scenario(FLEET)
    assert scenario.is_fleet
    assert [v.name for v in scenario.vehicles] == ['uav1', 'uav2']
    assert [v.namespace for v in scenario.vehicles] == ['/uav1', '/uav2']
    np.testing.assert_array_equal(scenario.start, [1.0, 1.0])
    np.testing.assert_array_equal(scenario.vehicle('uav2').goal, [1.0, 1.0])
    assert scenario.vehicle('uav2').parameters == {'controller': {'max_speed': 1.0}}
    assert scenario.vehicle('uav1').parameters == {}


def test_the_single_vehicle_form_is_one_unnamed_vehicle():
    scenario = paper_scenario()
    assert not scenario.is_fleet
    (only,) = scenario.vehicles
    assert only.name == '' and only.namespace == '/'
    np.testing.assert_array_equal(only.start, scenario.start)
    assert scenario.for_vehicle('') is scenario
    assert vehicle_for_namespace(scenario, '/anywhere') == ''


def test_each_vehicle_sees_the_others_as_moving_circles_after_the_obstacles():
    scenario = parse_scenario(FLEET)
    seen = scenario.for_vehicle('uav2', vehicle_radius=0.4)
    np.testing.assert_array_equal(seen.start, [13.0, 5.0])
    np.testing.assert_array_equal(seen.goal, [1.0, 1.0])
    assert [o.name for o in seen.obstacles] == ['a', 'uav1']
    other = seen.obstacles[1]
    assert other.vehicle and other.is_moving and other.radius == 0.4
    np.testing.assert_array_equal(other.center, [1.0, 1.0])
    assert not seen.obstacles[0].is_moving
    assert [v.name for v in seen.vehicles] == ['uav2']
    # A new goal moves the vehicle's own entry too.
    assert seen.with_goal([2.0, 2.0]).vehicles[0].goal.tolist() == [2.0, 2.0]
    assert scenario.for_vehicle('uav1').obstacles[1].radius == DEFAULT_VEHICLE_RADIUS


def test_markers_of_a_vehicle_move_it_in_the_other_vehicles_world():
    seen = parse_scenario(FLEET).for_vehicle('uav1')
    moved = list(seen.obstacles)
    moved[1] = moved[1].translated(np.array([-2.0, -1.0]))
    msg = obstacle_markers(tuple(moved), 3.0, 0)
    back = obstacles_from_markers(msg, seen.obstacles)
    np.testing.assert_allclose(back[1].center, [11.0, 4.0])
    assert back[1].vehicle


def test_nodes_find_their_vehicle_by_namespace():
    scenario = parse_scenario(FLEET)
    assert vehicle_for_namespace(scenario, '/uav2') == 'uav2'
    with pytest.raises(ScenarioError) as err:
        vehicle_for_namespace(scenario, '/')
    assert 'namespace / is none' in str(err.value) and '/uav1, /uav2' in str(err.value)
    with pytest.raises(ScenarioError, match="no vehicle named 'uav3'"):
        scenario.vehicle('uav3')


REFUSED = {
    'start and vehicles': (dict(FLEET, start=[1.0, 1.0]), 'start: give either'),
    'empty list': (dict(FLEET, vehicles=[]), 'vehicles: expected a non-empty list'),
    'not a list': (dict(FLEET, vehicles={'uav1': {}}), 'vehicles: expected a non-empty list'),
    'missing goal': (
        {**FLEET, 'vehicles': [{'name': 'uav1', 'start': [1.0, 1.0]}]},
        'vehicles[0].goal: missing',
    ),
    'bad name': (fleet_edit(1, 'name', 'uav 2'), 'vehicles[1].name'),
    'name with a slash': (fleet_edit(1, 'name', 'a/b'), 'vehicles[1].name'),
    'duplicate name': (fleet_edit(1, 'name', 'uav1'), "vehicles: duplicate name 'uav1'"),
    'name of an obstacle': (fleet_edit(1, 'name', 'a'), 'vehicles[1].name'),
    'unknown key': (fleet_edit(0, 'speed', 2.0), 'vehicles[0].speed: unknown key'),
    'start outside': (fleet_edit(1, 'start', [15.0, 1.0]), 'vehicles[1].start'),
    'goal in obstacle': (fleet_edit(0, 'goal', [7.0, 3.0]), 'vehicles[0].goal'),
    'starts too close': (fleet_edit(1, 'start', [1.5, 1.0]), 'vehicles[1].start: 0.500 m'),
    'goals too close': (fleet_edit(1, 'goal', [13.0, 4.6]), 'vehicles[1].goal: 0.400 m'),
    'parameters of an unknown node': (
        fleet_edit(0, 'parameters', {'sim': {'x': 1}}),
        'vehicles[0].parameters.sim: unknown key',
    ),
    'parameter value a mapping': (
        fleet_edit(0, 'parameters', {'planner': {'x': {'y': 1}}}),
        'vehicles[0].parameters.planner.x',
    ),
    'vehicle file not a string': (fleet_edit(0, 'vehicle_file', 3), 'vehicles[0].vehicle_file'),
    'too many': (
        {
            **FLEET,
            'field': {'size': [200.0, 6.0]},
            'vehicles': [
                {'name': f'v{i}', 'start': [1.0 + 2 * i, 1.0], 'goal': [1.0 + 2 * i, 5.0]}
                for i in range(65)
            ],
            'obstacles': [],
        },
        'vehicles: 65 vehicles, more than 64',
    ),
}


@pytest.mark.parametrize('case', sorted(REFUSED))
def test_an_invalid_fleet_is_refused_naming_the_key(case):
    raw, message = REFUSED[case]
    with pytest.raises(ScenarioError) as err:
        parse_scenario(raw)
    assert str(err.value).startswith(message), str(err.value)


def test_a_vehicle_file_is_found_beside_the_scenario(tmp_path):
    text = (
        'field: {size: [14.0, 6.0]}\n'
        'vehicles:\n'
        '  - {name: uav1, start: [1.0, 1.0], goal: [13.0, 5.0], vehicle_file: heavy.yaml}\n'
        '  - {name: uav2, start: [13.0, 5.0], goal: [1.0, 1.0], vehicle_file: /abs/v.yaml}\n'
    )
    (tmp_path / 'fleet.yaml').write_text(text)
    scenario = load_scenario(tmp_path / 'fleet.yaml')
    assert scenario.vehicle('uav1').vehicle_file == str(tmp_path / 'heavy.yaml')
    assert scenario.vehicle('uav2').vehicle_file == '/abs/v.yaml'
    assert scenario.vehicle('uav1').vehicle_file is not None


def test_a_node_loads_the_world_of_its_namespace(tmp_path):
    text = (
        'field: {size: [14.0, 6.0]}\n'
        'vehicles:\n'
        '  - {name: uav1, start: [1.0, 1.0], goal: [13.0, 5.0]}\n'
        '  - {name: uav2, start: [13.0, 5.0], goal: [1.0, 1.0]}\n'
    )
    (tmp_path / 'fleet.yaml').write_text(text)
    seen = load_vehicle_scenario(tmp_path / 'fleet.yaml', '/uav2', vehicle_radius=0.5)
    assert seen.goal.tolist() == [1.0, 1.0]
    assert [(o.name, o.radius) for o in seen.obstacles] == [('uav1', 0.5)]
    assert load_vehicle_scenario(None, '/uav2').name == paper_scenario().name
    with pytest.raises(ScenarioError, match='namespace / is none'):
        load_vehicle_scenario(tmp_path / 'fleet.yaml', '/')
