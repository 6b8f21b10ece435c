"""Eq. 1 (Z-X-Y rotation), its inverse, quaternions and eq. 3 (body rates vs Euler rates)."""

import math

import numpy as np
import pytest

from quad_model.rotation import (
    body_rates_from_euler_rates,
    euler_rates_from_body_rates,
    euler_rates_matrix,
    euler_zxy,
    quaternion_from_euler_zxy,
    quaternion_from_rotation,
    quaternion_from_yaw,
    rotation_from_quaternion,
    rotation_matrix_zxy,
    skew,
)

RNG = np.random.default_rng(4)
ANGLES = [
    (0.0, 0.0, 0.0),
    (0.3, -0.2, 1.0),
    (-1.2, 2.5, -3.0),
    (1.5, -3.1, 3.1),
    *[
        (RNG.uniform(-1.5, 1.5), RNG.uniform(-math.pi, math.pi), RNG.uniform(-math.pi, math.pi))
        for _ in range(50)
    ],
]


def _rx(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


def _ry(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def _rz(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


@pytest.mark.parametrize(('roll', 'pitch', 'yaw'), ANGLES)
def test_eq1_is_yaw_then_roll_then_pitch(roll, pitch, yaw):
    R = rotation_matrix_zxy(roll, pitch, yaw)
    np.testing.assert_allclose(R, _rz(yaw) @ _rx(roll) @ _ry(pitch), atol=1e-14)
    np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-14)
    assert np.linalg.det(R) == pytest.approx(1.0)


@pytest.mark.parametrize(('roll', 'pitch', 'yaw'), ANGLES)
def test_euler_round_trip(roll, pitch, yaw):
    back = euler_zxy(rotation_matrix_zxy(roll, pitch, yaw))
    np.testing.assert_allclose(back, (roll, pitch, yaw), atol=1e-12)


@pytest.mark.parametrize(('roll', 'pitch', 'yaw'), ANGLES)
def test_quaternion_round_trip(roll, pitch, yaw):
    R = rotation_matrix_zxy(roll, pitch, yaw)
    q = quaternion_from_rotation(R)
    assert np.linalg.norm(q) == pytest.approx(1.0)
    assert q[3] >= 0.0
    np.testing.assert_allclose(rotation_from_quaternion(q), R, atol=1e-14)
    np.testing.assert_allclose(
        euler_zxy(rotation_from_quaternion(q)), (roll, pitch, yaw), atol=1e-12
    )


def test_quaternion_is_xyzw_like_geometry_msgs():
    # A rotation of a about z is [0, 0, sin(a/2), cos(a/2)].
    q = quaternion_from_rotation(rotation_matrix_zxy(0.0, 0.0, 0.8))
    np.testing.assert_allclose(q, [0.0, 0.0, math.sin(0.4), math.cos(0.4)], atol=1e-15)
    q = quaternion_from_rotation(rotation_matrix_zxy(0.5, 0.0, 0.0))
    np.testing.assert_allclose(q, [math.sin(0.25), 0.0, 0.0, math.cos(0.25)], atol=1e-15)


def test_gimbal_lock_still_reproduces_the_rotation():
    R = rotation_matrix_zxy(math.pi / 2, 0.4, 0.3)
    np.testing.assert_allclose(rotation_matrix_zxy(*euler_zxy(R)), R, atol=1e-9)


def _body_rates_by_finite_differences(angles, rates, h=1e-6):
    angles, rates = np.asarray(angles), np.asarray(rates)
    R = rotation_matrix_zxy(*angles)
    dR = rotation_matrix_zxy(*(angles + h * rates)) - rotation_matrix_zxy(*(angles - h * rates))
    omega_hat = R.T @ dR / (2 * h)  # [w_B]x = R^T dR/dt
    return np.array([omega_hat[2, 1], omega_hat[0, 2], omega_hat[1, 0]])


@pytest.mark.parametrize(('roll', 'pitch', 'yaw'), ANGLES[:20])
def test_eq3_matches_finite_differences_of_the_rotation(roll, pitch, yaw):
    rates = RNG.normal(size=3)
    expected = _body_rates_by_finite_differences((roll, pitch, yaw), rates)
    got = body_rates_from_euler_rates(roll, pitch, rates)
    np.testing.assert_allclose(got, expected, atol=1e-8)
    np.testing.assert_allclose(euler_rates_from_body_rates(roll, pitch, got), rates, atol=1e-9)


def test_eq3_as_printed_disagrees_with_the_rotation():
    # The printed top-right entry is +cos(roll) sin(pitch); the rotation says minus.
    roll, pitch = 0.3, 0.5
    printed = euler_rates_matrix(roll, pitch)
    printed[0, 2] = +math.cos(roll) * math.sin(pitch)
    rates = np.array([0.0, 0.0, 1.0])  # pure yaw rate exposes the entry
    expected = _body_rates_by_finite_differences((roll, pitch, 0.2), rates)
    assert abs((printed @ rates)[0] - expected[0]) > 0.5
    assert (euler_rates_matrix(roll, pitch) @ rates)[0] == pytest.approx(expected[0], abs=1e-8)


def test_skew_is_the_cross_product():
    a, b = RNG.normal(size=3), RNG.normal(size=3)
    np.testing.assert_allclose(skew(a) @ b, np.cross(a, b), atol=1e-15)


def test_the_yaw_quaternion_is_eq1_s_with_no_roll_or_pitch():
    for yaw in np.linspace(-math.pi, math.pi, 2001):
        expected = quaternion_from_euler_zxy(0.0, 0.0, float(yaw))
        assert np.allclose(quaternion_from_yaw(float(yaw)), expected, rtol=0.0, atol=1e-15)
    assert quaternion_from_yaw(0.0) == (0.0, 0.0, 0.0, 1.0)
