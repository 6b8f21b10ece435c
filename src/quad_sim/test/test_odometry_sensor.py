"""The odometry sensor: the noise's statistics per axis, the delay to the period, the rate,
the fraction lost, the seed, and the perfect sensor handing out the true state itself."""

from __future__ import annotations

import math

import numpy as np
import pytest

from apf_world.odometry import OdometrySettings
from quad_model.rotation import rotation_matrix_zxy
from quad_sim.odometry_sensor import (
    OdometryError,
    OdometrySensor,
    odometry_covariance,
    small_rotation,
)

PERIOD = 0.01
SAMPLES = 20_000
ROTATION = rotation_matrix_zxy(0.1, -0.2, 0.7)


def state(k: int) -> tuple[np.ndarray, ...]:
    """A true state that changes every period, so a sample shows which period it is."""
    position = np.array([0.01 * k, -0.02 * k, 1.0 + 1e-4 * k])
    velocity = np.array([1.0, -2.0, 0.01 * k])
    rates = np.array([0.1, 0.2, 1e-3 * k])
    return position, velocity, ROTATION, rates


def fly(settings: OdometrySettings, periods: int, stream: int = 0):
    """The sensor over ``periods``: [(k, true state, sample or None)]."""
    sensor = OdometrySensor(settings, PERIOD, stream)
    out = []
    for k in range(periods):
        truth = state(k)
        out.append((k, truth, sensor.sense(k * PERIOD, *truth)))
    return sensor, out


def rotation_vector(r: np.ndarray) -> np.ndarray:
    """The inverse of ``small_rotation`` for angles below pi."""
    angle = math.acos(max(-1.0, min(1.0, (np.trace(r) - 1.0) / 2.0)))
    axis = np.array([r[2, 1] - r[1, 2], r[0, 2] - r[2, 0], r[1, 0] - r[0, 1]])
    if angle < 1e-12:
        return axis / 2.0
    return axis * angle / (2.0 * math.sin(angle))


def test_the_noise_has_zero_mean_and_its_sigma_on_every_axis():
    settings = OdometrySettings(
        position_noise=0.03, velocity_noise=0.05, attitude_noise=0.01, rate_noise=0.02, seed=7
    )
    _, samples = fly(settings, SAMPLES)
    errors = {'position': [], 'velocity': [], 'attitude': [], 'rate': []}
    for k, (p, v, r, w), sample in samples:
        assert sample.stamp == k * PERIOD
        errors['position'].append(sample.position - p)
        errors['velocity'].append(sample.velocity - v)
        errors['attitude'].append(rotation_vector(r.T @ sample.rotation))
        errors['rate'].append(sample.body_rates - w)
        # Still a rotation.
        assert np.allclose(sample.rotation.T @ sample.rotation, np.eye(3), atol=1e-12)
    sigmas = {'position': 0.03, 'velocity': 0.05, 'attitude': 0.01, 'rate': 0.02}
    for name, sigma in sigmas.items():
        e = np.array(errors[name])
        # The mean within 4 standard errors; the sigma within 3 % (its standard error
        # over 20,000 samples is 0.5 %).
        assert np.all(np.abs(e.mean(axis=0)) < 4.0 * sigma / math.sqrt(SAMPLES)), name
        assert np.all(np.abs(e.std(axis=0) / sigma - 1.0) < 0.03), name
        # The axes are independent.
        c = np.corrcoef(e.T)
        assert np.all(np.abs(c[np.triu_indices(3, 1)]) < 0.03), name


def test_a_delay_hands_out_the_state_of_its_periods_earlier_stamped_when_measured():
    settings = OdometrySettings(delay=0.03)
    sensor, samples = fly(settings, 50)
    assert sensor.delay_periods == 3
    assert [sample for _, _, sample in samples[:3]] == [None] * 3
    for k, _, sample in samples[3:]:
        p, v, r, w = state(k - 3)
        assert sample.stamp == pytest.approx((k - 3) * PERIOD, abs=1e-15)
        assert np.array_equal(sample.position, p) and np.array_equal(sample.velocity, v)
        assert np.array_equal(sample.rotation, r) and np.array_equal(sample.body_rates, w)


def test_a_rate_below_the_odometry_rate_measures_every_kth_period():
    sensor, samples = fly(OdometrySettings(rate=25.0), 40)
    assert sensor.every == 4
    handed = [k for k, _, sample in samples if sample is not None]
    assert handed == list(range(0, 40, 4))
    # With a delay: the same measurements, two periods later.
    sensor, samples = fly(OdometrySettings(rate=25.0, delay=0.02), 40)
    assert [k for k, _, s in samples if s is not None] == list(range(2, 40, 4))
    assert [round(s.stamp / PERIOD) for _, _, s in samples if s is not None] == list(
        range(0, 38, 4)
    )


def test_the_fraction_dropped_is_the_probability():
    drop = 0.2
    sensor, samples = fly(OdometrySettings(drop=drop, seed=3), SAMPLES)
    lost = sum(sample is None for _, _, sample in samples)
    assert lost == sensor.dropped and sensor.published == SAMPLES - lost
    # Within 4 binomial standard deviations (0.28 % of the samples).
    assert abs(lost / SAMPLES - drop) < 4.0 * math.sqrt(drop * (1 - drop) / SAMPLES)


def test_the_same_seed_gives_the_same_odometry_and_another_seed_or_stream_another():
    settings = OdometrySettings(position_noise=0.01, attitude_noise=0.01, drop=0.1, seed=5)

    def positions(s, stream=0):
        return [None if x is None else x.position.tolist() for _, _, x in fly(s, 3000, stream)[1]]

    first = positions(settings)
    assert positions(settings) == first
    assert positions(OdometrySettings(position_noise=0.01, drop=0.1, seed=6)) != first
    assert positions(settings, stream=1) != first
    # The noise of a period does not depend on the rate: every other period of a 50 Hz
    # sensor is the 100 Hz sensor's sample.
    half = positions(OdometrySettings(position_noise=0.01, attitude_noise=0.01, drop=0.1,
                                      seed=5, rate=50.0))  # fmt: skip
    assert half[::2] == first[::2] and all(x is None for x in half[1::2])


def test_the_perfect_sensor_hands_out_the_true_state_itself():
    sensor = OdometrySensor(OdometrySettings(seed=9), PERIOD)
    truth = state(4)
    sample = sensor.sense(0.04, *truth)
    handed = (sample.position, sample.velocity, sample.rotation, sample.body_rates)
    assert all(a is b for a, b in zip(truth, handed, strict=True))
    odom = {'stamp': 0.04, 'position': truth[0], 'velocity': truth[1],
            'rotation': truth[2], 'body_rates': truth[3]}  # fmt: skip
    assert sensor(0.05, odom) is odom


def test_settings_that_do_not_fit_the_odometry_period_are_refused_in_one_line():
    with pytest.raises(OdometryError, match=r'odometry\.delay: 0\.025 s is not a whole'):
        OdometrySensor(OdometrySettings(delay=0.025), PERIOD)
    with pytest.raises(OdometryError, match=r'odometry\.rate: 30 Hz does not divide'):
        OdometrySensor(OdometrySettings(rate=30.0), PERIOD)
    with pytest.raises(OdometryError, match=r'odometry\.rate: 200 Hz is above'):
        OdometrySensor(OdometrySettings(rate=200.0), PERIOD)
    # 0.05 s at 100 Hz is five periods, despite the float.
    assert OdometrySensor(OdometrySettings(delay=0.05), PERIOD).delay_periods == 5
    assert OdometrySensor(OdometrySettings(rate=100.0), PERIOD).every == 1


def test_the_covariance_is_the_noise_squared_on_the_diagonal():
    pose, twist = odometry_covariance(
        OdometrySettings(position_noise=0.03, velocity_noise=0.05, attitude_noise=0.01)
    )
    assert [pose[7 * i] for i in range(6)] == pytest.approx([9e-4] * 3 + [1e-4] * 3)
    assert [twist[7 * i] for i in range(6)] == pytest.approx([2.5e-3] * 3 + [0.0] * 3)
    assert sum(pose) == pytest.approx(3 * 9e-4 + 3 * 1e-4)


def test_a_small_rotation_is_rodrigues():
    phi = np.array([0.3, -0.2, 0.5])
    r = small_rotation(phi)
    assert np.allclose(r.T @ r, np.eye(3), atol=1e-14)
    assert np.allclose(r @ phi, phi, atol=1e-14)  # the axis is fixed
    assert rotation_vector(r) == pytest.approx(phi)
