"""The scenario's odometry key (beyond the paper): a perfect sensor by default, its values,
and a one-line refusal naming the key for each bad one."""

import pytest

from apf_world.odometry import OdometrySettings
from apf_world.scenario import ScenarioError, paper_scenario, parse_scenario

BASE = {'name': 'odom', 'field': {'size': [14.0, 6.0]}, 'start': [1.0, 1.0], 'goal': [13.0, 5.0]}


def test_a_perfect_sensor_is_the_default():
    for scenario in (paper_scenario(), parse_scenario(BASE)):
        assert scenario.odometry == OdometrySettings()
        assert scenario.odometry.perfect and not scenario.odometry.noisy
    assert parse_scenario({**BASE, 'odometry': {}}).odometry.perfect
    # A seed alone changes nothing.
    assert parse_scenario({**BASE, 'odometry': {'seed': 3}}).odometry.perfect


def test_the_issue_s_example_is_read():
    odometry = {'position_noise': 0.03, 'velocity_noise': 0.05, 'attitude_noise': 0.01,
                'delay': 0.02, 'rate': 50, 'drop': 0.0, 'seed': 7}  # fmt: skip
    settings = parse_scenario({**BASE, 'odometry': odometry}).odometry
    assert settings == OdometrySettings(0.03, 0.05, 0.01, 0.0, 0.02, 50.0, 0.0, 7)
    assert type(settings.rate) is float and not settings.perfect and settings.noisy
    late = parse_scenario({**BASE, 'odometry': {'delay': 0.05}}).odometry
    assert not late.perfect and not late.noisy


@pytest.mark.parametrize(
    ('odometry', 'message'),
    [
        ([0.03], 'odometry: expected a mapping, got [0.03]'),
        ({'noise': 0.03}, 'odometry.noise: unknown key (allowed: attitude_noise, delay, drop,'),
        ({'position_noise': -0.01}, 'odometry.position_noise: -0.01 m is outside [0, 1] m'),
        ({'velocity_noise': 6.0}, 'odometry.velocity_noise: 6 m/s is outside [0, 5] m/s'),
        ({'attitude_noise': 0.6}, 'odometry.attitude_noise: 0.6 rad is outside [0, 0.5] rad'),
        ({'rate_noise': float('nan')}, 'odometry.rate_noise: must be finite, got nan'),
        ({'delay': 2.0}, 'odometry.delay: 2 s is outside [0, 1] s'),
        ({'rate': 2000}, 'odometry.rate: 2000 Hz is outside [0, 1000] Hz'),
        ({'drop': 1.0}, 'odometry.drop: 1 is not a probability in [0, 1)'),
        ({'position_noise': '0.03'}, "odometry.position_noise: expected a number, got '0.03'"),
        ({'delay': True}, 'odometry.delay: expected a number, got True'),
        ({'seed': -1}, 'odometry.seed: -1 is outside [0, 4294967295]'),
    ],
)
def test_a_bad_odometry_is_refused_naming_its_key(odometry, message):
    with pytest.raises(ScenarioError) as err:
        parse_scenario({**BASE, 'odometry': odometry})
    assert str(err.value).startswith(message)
    assert '\n' not in str(err.value)


GUST = {'gains': 'gust', 'disturbance_rejection': 'observer'}


@pytest.mark.parametrize(
    ('odometry', 'message'),
    [
        ({'delay': 0.1}, "got 0.1 s + 0.02 s (apf_mission's rate 50 Hz)"),
        ({'delay': 0.08, 'rate': 25}, 'got 0.08 s + 0.04 s (odometry.rate 25 Hz)'),
        ({'delay': 0.06, 'rate': 12.5}, 'got 0.06 s + 0.08 s (odometry.rate 12.5 Hz)'),
        ({'delay': 0.095, 'rate': 100}, 'got 0.095 s + 0.01 s (odometry.rate 100 Hz)'),
        ({'delay': 1.0, 'rate': 1}, 'got 1 s + 1 s (odometry.rate 1 Hz)'),
    ],
)
def test_the_gust_set_on_late_odometry_is_refused_naming_both_and_the_bound(odometry, message):
    with pytest.raises(ScenarioError) as err:
        parse_scenario({**BASE, 'controller': GUST, 'odometry': odometry})
    text = str(err.value)
    assert text.startswith('controller.gains: gust needs odometry.delay plus the measurement')
    assert 'at most 0.1 s' in text and message in text and '\n' not in text


@pytest.mark.parametrize(
    'odometry', [{}, {'delay': 0.02}, {'delay': 0.06}, {'delay': 0.08},
                 {'delay': 0.06, 'rate': 25}, {'delay': 0.09, 'rate': 100}, {'rate': 10}],
)  # fmt: skip
def test_the_gust_set_on_prompt_odometry_and_other_sets_on_late_odometry_are_read(odometry):
    scenario = parse_scenario({**BASE, 'controller': GUST, 'odometry': odometry})
    assert scenario.controller.gains == 'gust'
    # The paper's gains fly any delay the sensor allows.
    late = {**BASE, 'controller': {'gains': 'paper'}, 'odometry': {'delay': 0.5, 'rate': 2}}
    assert parse_scenario(late).odometry.delay == 0.5
