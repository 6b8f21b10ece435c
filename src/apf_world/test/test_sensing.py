"""The scenario's ``sensing:`` key: the default is today's known world, lidar's keys read
into the scanner, the refusals named, and the world a sensing vehicle is told."""

import pytest

from apf_world.lidar import LidarSettings
from apf_world.scenario import ScenarioError, parse_scenario
from apf_world.sensing import KNOWN, LIDAR, Sensing, told_world

RAW = {
    'name': 's',
    'field': {'size': [10.0, 6.0]},
    'start': [1.0, 1.0],
    'goal': [9.0, 5.0],
    'obstacles': [{'name': 'a', 'circle': {'center': [5.0, 3.0], 'radius': 0.5}}],
}


def scenario(**keys):
    return parse_scenario({**RAW, **keys})


def test_without_the_key_the_world_is_known():
    assert scenario().sensing == Sensing()
    assert scenario().sensing.mode == KNOWN and not scenario().sensing.lidar
    assert scenario(sensing={'mode': 'known'}).sensing == Sensing()


def test_lidar_keys_make_the_scanner():
    sensing = scenario(
        sensing={'mode': 'lidar', 'beams': 90, 'range': 4, 'rate': 5, 'noise': 0.02,
                 'dropout': 0.1, 'seed': 9, 'unknown': 'occupied'}
    ).sensing  # fmt: skip
    assert sensing.mode == LIDAR and sensing.lidar and sensing.unknown == 'occupied'
    lidar = sensing.lidar_settings()
    assert (lidar.beams, lidar.range_max, lidar.rate, lidar.noise) == (90, 4.0, 5.0, 0.02)
    assert (lidar.dropout, lidar.seed, lidar.period) == (0.1, 9, 0.2)
    # the defaults are the scanner's own
    default = scenario(sensing={'mode': 'lidar'}).sensing.lidar_settings()
    assert default == LidarSettings()


@pytest.mark.parametrize(
    ('value', 'message'),
    [
        ({'mode': 'sonar'}, 'sensing.mode: expected known or lidar'),
        ({'beams': 90}, 'sensing.beams: only with sensing.mode: lidar'),
        ({'mode': 'lidar', 'beams': 0}, 'sensing.beams: expected an integer in [1, 4096]'),
        ({'mode': 'lidar', 'range': 0.01}, 'sensing.range: 0.01 m is below the limit 0.05 m'),
        ({'mode': 'lidar', 'range': 1e3}, 'sensing.range: 1000 m is above the limit 100 m'),
        ({'mode': 'lidar', 'rate': 1000}, 'sensing.rate: 1000 Hz is above the limit 100 Hz'),
        ({'mode': 'lidar', 'noise': -1}, 'sensing.noise: must not be negative'),
        ({'mode': 'lidar', 'dropout': 1}, 'sensing.dropout: 1 is above the limit 0.99'),
        ({'mode': 'lidar', 'seed': -1}, 'sensing.seed: -1 is outside'),
        ({'mode': 'lidar', 'unknown': 'maybe'}, 'sensing.unknown: expected free or occupied'),
        ({'mode': 'lidar', 'fov': 1}, 'sensing.fov: unknown key'),
        ('lidar', 'sensing: expected a mapping'),
    ],
)
def test_a_bad_value_is_refused_naming_the_key(value, message):
    with pytest.raises(ScenarioError) as err:
        scenario(sensing=value)
    assert message in str(err.value)


def test_a_sensing_vehicle_is_told_the_field_and_the_other_vehicles_only():
    fleet = parse_scenario(
        {
            **{k: v for k, v in RAW.items() if k not in ('start', 'goal')},
            'vehicles': [
                {'name': 'uav1', 'start': [1.0, 1.0], 'goal': [9.0, 5.0]},
                {'name': 'uav2', 'start': [9.0, 1.0], 'goal': [1.0, 5.0]},
            ],
            'sensing': {'mode': 'lidar'},
        }
    )
    seen = fleet.for_vehicle('uav1')
    told = told_world(seen)
    assert [o.name for o in told.obstacles] == ['uav2']
    assert told.occupancy is None and list(told.field_size) == [10.0, 6.0]
    assert list(told.goal) == [9.0, 5.0]


def test_the_shipped_sensed_map_scenario_flies_on_its_scans():
    from apf_world.scenario import embedded_scenario_path, load_scenario

    path = embedded_scenario_path().parent / 'turtlebot3_world_sensed.yaml'
    scenario = load_scenario(path)
    assert scenario.sensing.lidar and scenario.occupancy is not None
    known = load_scenario(path.parent / 'turtlebot3_world.yaml')
    assert list(scenario.start) == list(known.start) and list(scenario.goal) == list(known.goal)
