"""Trajectory design: continuity, limits, corners, replanning without a jump."""

import itertools

import numpy as np
import pytest

from quad_controller.trajectory import (
    TrajectoryError,
    TrajectoryLimits,
    clean_waypoints,
    design_from_state,
    design_trajectory,
    lead_distance,
)

DT = 0.001  # sampling finer than the design grid, to see the interpolation too
L_PATH = np.array([[1.0, 1.0, 1.0], [5.0, 1.0, 1.0], [5.0, 4.0, 1.0]])


def dense(trajectory, t_from=None, t_to=None):
    t_from = trajectory.start_time - 0.5 if t_from is None else t_from
    t_to = trajectory.end_time + 0.5 if t_to is None else t_to
    times = np.arange(t_from, t_to, DT)
    return (times, *trajectory.sample_many(times))


def distance_to_polyline(points, polyline):
    best = np.full(len(points), np.inf)
    for a, b in itertools.pairwise(polyline):
        w = np.clip((points - a) @ (b - a) / ((b - a) @ (b - a)), 0.0, 1.0)
        best = np.minimum(best, np.linalg.norm(points - (a + np.outer(w, b - a)), axis=1))
    return best


@pytest.mark.parametrize(
    'limits',
    [TrajectoryLimits(), TrajectoryLimits(max_speed=2.0, max_acceleration=3.0, max_jerk=10.0)],
)
def test_limits_hold_and_profile_is_continuous(limits):
    trajectory = design_trajectory(L_PATH, limits, start_time=3.0)
    _, p, v, a = dense(trajectory)
    speed = np.linalg.norm(v, axis=1)
    accel = np.linalg.norm(a, axis=1)
    assert speed.max() <= limits.max_speed * (1 + 1e-9)
    assert accel.max() <= limits.max_acceleration * (1 + 1e-9)
    assert speed.max() > 0.5 * limits.max_speed  # it does move near the limit
    # Continuity: per fine step, no jump larger than the next derivative's bound allows.
    assert np.abs(np.diff(p, axis=0)).max() <= limits.max_speed * DT * 1.01
    assert np.abs(np.diff(v, axis=0)).max() <= limits.max_acceleration * DT * 1.01
    assert np.abs(np.diff(a, axis=0)).max() <= limits.max_jerk * DT * 1.01
    # Starts and ends at rest, on the first and last waypoint.
    np.testing.assert_allclose(p[0], L_PATH[0], atol=1e-12)
    np.testing.assert_allclose(p[-1], L_PATH[-1], atol=1e-9)
    assert np.linalg.norm(v[0]) < 1e-4 and np.linalg.norm(v[-1]) < 1e-9


def test_velocity_and_acceleration_are_the_derivatives():
    trajectory = design_trajectory(L_PATH)
    _times, p, v, a = dense(trajectory)
    np.testing.assert_allclose(np.gradient(p, DT, axis=0), v, atol=0.01)
    np.testing.assert_allclose(np.gradient(v, DT, axis=0), a, atol=0.05)


def test_corner_is_cut_within_the_tolerance():
    for tolerance in (0.05, 0.1, 0.3):
        trajectory = design_trajectory(L_PATH, TrajectoryLimits(corner_tolerance=tolerance))
        _, p, _, _ = dense(trajectory)
        deviation = distance_to_polyline(p, L_PATH).max()
        assert deviation <= 1.2 * tolerance, (tolerance, deviation)


def test_altitude_and_dense_waypoints():
    # A densely sampled arc, as the potential field gives, at altitude 1.5 m.
    angle = np.linspace(0.0, np.pi / 2, 80)
    arc = np.column_stack([2 + 2 * np.cos(angle), 2 * np.sin(angle), np.full(80, 1.5)])
    trajectory = design_trajectory(arc)
    _, p, _v, a = dense(trajectory)
    np.testing.assert_allclose(p[:, 2], 1.5, atol=1e-9)
    assert distance_to_polyline(p, arc).max() < 0.12
    assert np.linalg.norm(a, axis=1).max() <= 1.0 + 1e-9


def test_start_position_is_prepended():
    trajectory = design_trajectory(L_PATH, start_position=np.array([0.0, 0.0, 0.0]))
    np.testing.assert_allclose(trajectory.sample(0.0).position, [0.0, 0.0, 0.0])
    np.testing.assert_allclose(trajectory.sample(1e6).position, L_PATH[-1], atol=1e-9)


@pytest.mark.parametrize('t_replan', [2.0, 4.37, 7.5, 100.0])
def test_replan_has_no_jump_and_keeps_limits(t_replan):
    limits = TrajectoryLimits()
    old = design_trajectory(L_PATH, limits, start_time=1.0)
    new_plan = np.array([[3.0, 1.0, 1.0], [3.0, 5.0, 1.5], [1.0, 5.0, 1.5]])
    new = old.replanned(new_plan, t_replan)
    assert new.start_time <= t_replan < new.start_time + limits.sample_period + 1e-12
    a, b = old.sample(new.start_time), new.sample(new.start_time)
    np.testing.assert_allclose(a.position, b.position, atol=1e-12)
    # Velocity and acceleration change by at most one grid step of the bounds.
    assert np.linalg.norm(a.velocity - b.velocity) <= limits.max_acceleration * 0.01
    assert np.linalg.norm(a.acceleration - b.acceleration) <= limits.max_jerk * 0.01 * 1.01
    _, p, v, acc = dense(new, new.start_time)
    assert np.linalg.norm(v, axis=1).max() <= limits.max_speed * (1 + 1e-9)
    assert np.linalg.norm(acc, axis=1).max() <= limits.max_acceleration * (1 + 1e-9)
    assert np.abs(np.diff(acc, axis=0)).max() <= limits.max_jerk * DT * 1.01
    np.testing.assert_allclose(p[-1], new_plan[-1], atol=1e-9)


def test_bad_waypoints_are_refused():
    with pytest.raises(TrajectoryError, match='finite'):
        design_trajectory(np.array([[0.0, 0.0, np.nan]]))
    with pytest.raises(TrajectoryError, match=r'\(N, 3\)'):
        design_trajectory(np.zeros((3, 2)))
    with pytest.raises(TrajectoryError, match='max_speed'):
        TrajectoryLimits(max_speed=0.0).validated()
    assert len(clean_waypoints(np.array([[0, 0, 1], [0, 0, 1], [1, 0, 1.0]]))) == 2


def test_single_waypoint_holds():
    trajectory = design_trajectory(np.array([[2.0, 3.0, 1.0]]))
    ref = trajectory.sample(5.0)
    np.testing.assert_allclose(ref.position, [2.0, 3.0, 1.0])
    assert np.all(ref.velocity == 0.0) and np.all(ref.acceleration == 0.0)


def test_frequent_replans_of_the_same_plan_do_not_slow_it_down():
    """A planner that republishes its path every 0.25 s (moving obstacles): each replan
    joins the same polyline where the raw motion already is, so the reference barely
    changes (the short link onto the new plan is not taken for a corner). A replan may
    pass the corner a little sooner than the single design: its caps near the start are
    measured (the cut it makes), not bounded, and must stay within the tolerance."""
    once = design_trajectory(L_PATH)
    chain = [once]
    for t in np.arange(0.25, once.duration, 0.25):
        chain.append(chain[-1].replanned(L_PATH, t))
    times = np.arange(0.0, once.end_time, 0.01)
    p_once, _, _ = once.sample_many(times)
    p_chain = np.array(
        [next(c for c in reversed(chain) if c.start_time <= t).sample(t).position for t in times]
    )

    def arrival(p):
        return times[np.argmax(np.linalg.norm(p - L_PATH[-1], axis=1) < 1e-3)]

    assert arrival(p_once) - 0.5 < arrival(p_chain) < arrival(p_once) + 0.1  # never slower
    # As close to the polyline as a single design (the corner's caps are carried over).
    assert distance_to_polyline(p_chain, L_PATH).max() <= 1.2 * TrajectoryLimits().corner_tolerance


def test_a_slow_vehicle_turns_onto_a_new_plan_without_a_speed_dip():
    """Crawling at 0.1 m/s across a new plan that leaves at a right angle: the corner is
    entered so slowly that the filters hardly cut it, so the link is not capped (it was
    held at 0.2 m/s over the filters' reach) and the reference stays within the
    tolerance of the way the raw motion goes."""
    limits = TrajectoryLimits()
    position, velocity = np.array([2.0, 2.0, 1.0]), np.array([0.1, 0.0, 0.0])
    plan = np.array([[2.0, 2.0, 1.0], [2.0, 6.0, 1.0]])
    trajectory = design_from_state(plan, limits, position, velocity, 0.0)
    times, p, v, _ = dense(trajectory, 0.0, trajectory.end_time)
    speed = np.linalg.norm(v, axis=1)
    assert times[np.argmax(speed >= 0.9 * limits.max_speed)] < 3.0  # 4.2 s when capped
    lead = 2.0 + lead_distance(limits, velocity)[0]
    assert p[:, 0].max() <= lead + limits.corner_tolerance
    assert p[:, 0].min() >= 2.0 - limits.corner_tolerance


def test_a_link_whose_cut_would_exceed_the_tolerance_keeps_its_caps():
    """At 0.6 m/s the filters carry the reference well past a right-angled plan: the
    measured cut exceeds the tolerance, so the link's corners are capped as before."""
    limits = TrajectoryLimits()
    plan = np.array([[2.0, 2.0, 1.0], [2.0, 6.0, 1.0]])
    trajectory = design_from_state(plan, limits, plan[0], np.array([0.6, 0.0, 0.0]), 0.0)
    assert trajectory._motion.vertex_caps[:2].max() < limits.max_speed
