"""The whole system on a sensor's odometry, beyond the paper: `apf_mission` flies the small
scenario in a light steady wind with noisy, late, 50 Hz odometry that loses some
measurements (test/scenarios/noisy.yaml). The controller flies on quad/odom; the bag
holds the truth and the wind beside it, every period; the judges and the analysis measure
against the truth and say so; flown twice, the flight is the same to the bit."""

from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from ros_helpers import scenario_path

from apf_mission.mission import MissionConfig, format_report, run_mission
from apf_mission.mission_core import Limits, Outcome
from apf_world.odometry import OdometrySettings
from apf_world.scenario import load_scenario
from quad_sim.odometry_sensor import OdometrySensor

pytestmark = pytest.mark.ros

PERIOD_NS = 20_000_000  # the mission's 50 Hz lockstep


@pytest.fixture(scope='module')
def flight(tmp_path_factory):
    out = tmp_path_factory.mktemp('sensed')
    return run_mission(
        MissionConfig(
            scenario_path=scenario_path('noisy'),
            bag=out / 'noisy.mcap',
            quiet=True,
            limits=Limits(sim_time=60.0, wall_time=240.0),
        )
    )


def by_stamp(bag: Path, topic: str) -> dict[int, object]:
    """The messages of ``topic`` by header stamp (ns), the first of each."""
    out: dict[int, object] = {}
    with open(bag, 'rb') as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for _, _, _, msg in reader.iter_decoded_messages(topics=[topic]):
            stamp = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
            out.setdefault(stamp, msg)
    return out


def _xyz(msg) -> np.ndarray:
    p = msg.pose.pose.position
    return np.array([p.x, p.y, p.z])


def test_the_noisy_late_flight_reaches_its_goal_measured_against_the_truth(flight):
    assert flight.outcome is Outcome.REACHED, flight.reason
    a = flight.analysis
    assert a is not None, flight.analysis_error
    assert a['state_source'] == 'quad/odom_truth'
    assert a['collided'] is False and a['reached_goal'] is True
    assert a['min_clearance_m'] > 0.0 and a['tracking_rmse_m'] < 0.2
    assert 'measured against       the true state (quad/odom_truth' in format_report(flight)


def test_the_bag_holds_the_truth_and_the_wind_every_period_beside_the_sensor(flight):
    truth = by_stamp(flight.bag, '/quad/odom_truth')
    wind = by_stamp(flight.bag, '/world/wind')
    sensed = by_stamp(flight.bag, '/quad/odom')
    end = max(truth)
    # From t = 0 to the end, every period (the start gate waits for the recorder on them).
    assert sorted(truth) == list(range(0, end + 1, PERIOD_NS))
    assert sorted(wind)[: len(truth)] == sorted(truth)
    winds = {(m.vector.x, m.vector.y, m.vector.z) for m in wind.values()}
    assert winds == {(0.3, 0.1, 0.0)} and wind[0].header.frame_id == 'map'  # steady
    # The sensor: measured every period, 20 ms late, about one in twenty lost; each
    # measurement is the truth of its stamp plus 1 cm of noise per axis.
    assert 0.85 * len(truth) < len(sensed) < 0.99 * len(truth)
    errors = np.array([_xyz(m) - _xyz(truth[s]) for s, m in sensed.items() if s in truth])
    assert 0.007 < errors.std() < 0.013 and np.abs(errors.mean(axis=0)).max() < 0.003
    assert sensed[0].pose.covariance[0] == pytest.approx(1e-4)


def test_the_same_sensed_mission_twice_flies_the_same_to_the_bit(flight, tmp_path):
    again = run_mission(
        MissionConfig(
            scenario_path=scenario_path('noisy'),
            bag=tmp_path / 'again.mcap',
            quiet=True,
            limits=Limits(sim_time=60.0, wall_time=240.0),
        )
    )
    assert again.outcome is Outcome.REACHED, again.reason
    first, second = (by_stamp(f.bag, '/quad/odom_truth') for f in (flight, again))
    common = sorted(set(first) & set(second))
    assert len(common) > 0.9 * min(len(first), len(second))
    # Lockstep on a noisy, late, lossy sensor is deterministic: the same draws, the same
    # answers taken, the same flight.
    assert all(np.array_equal(_xyz(first[s]), _xyz(second[s])) for s in common)
    sensed = [by_stamp(f.bag, '/quad/odom') for f in (flight, again)]
    shared = sorted(set(sensed[0]) & set(sensed[1]))
    assert all(np.array_equal(_xyz(sensed[0][s]), _xyz(sensed[1][s])) for s in shared)


def longest_wait(settings: OdometrySettings, periods: int) -> float:
    """The longest the controller goes from a measurement's stamp to the next one handed
    out, over ``periods`` of the mission's 50 Hz (s)."""
    sensor = OdometrySensor(settings, PERIOD_NS * 1e-9)
    zero, last, longest = np.zeros(3), 0.0, 0.0
    for k in range(periods):
        if sensor.sense(k * PERIOD_NS * 1e-9, zero, zero, np.eye(3), zero) is not None:
            t = k * PERIOD_NS * 1e-9
            longest, last = max(longest, t - last), t
    return longest + settings.delay


def test_replans_around_a_mover_on_a_late_lossy_sensor_are_the_same_flown_twice(tmp_path):
    # The premise: over the flight (20 s at most) no run of lost measurements outlasts the
    # controller's odom_timeout (0.1 s), whose failsafe timer would race the odometry
    # (docs/simulator.md).
    settings = load_scenario(scenario_path('crossing_sensed')).odometry
    assert longest_wait(settings, 1000) < 0.1 - 0.01
    runs = [
        run_mission(
            MissionConfig(
                scenario_path=scenario_path('crossing_sensed'),
                bag=tmp_path / f'crossing_{i}.mcap',
                quiet=True,
                limits=Limits(sim_time=60.0, wall_time=300.0),
            )
        )
        for i in range(2)
    ]
    for run in runs:
        assert run.outcome is Outcome.REACHED, run.reason
        assert run.analysis['collided'] is False and len(run.plans) > 5  # replanned
        assert run.sim_time < 20.0
    first, second = (by_stamp(r.bag, '/quad/odom_truth') for r in runs)
    common = sorted(set(first) & set(second))
    assert len(common) > 0.9 * min(len(first), len(second))
    assert all(np.array_equal(_xyz(first[s]), _xyz(second[s])) for s in common)
