"""Planning against where the moving obstacles are going (apf_planner.prediction)."""

from __future__ import annotations

import numpy as np
import pytest

from apf_planner.planner import plan
from apf_planner.prediction import END_ROOM, predicted_scenario, swept_obstacles
from apf_world.clearance import source_clearances
from apf_world.motion import trajectory
from apf_world.scenario import PLANNER_METHODS, Obstacle, paper_scenario, parse_scenario

HORIZON = 4.0


def _crossing(velocity=(0.0, 0.5), center=(6.0, 1.2), radius=0.4, robot_radius=0.37):
    raw = {
        'name': 'crossing',
        'field': {'size': [14.0, 6.0]},
        'start': [1.5, 3.0],
        'goal': [12.5, 3.0],
        'obstacles': [
            {
                'name': 'mover',
                'circle': {'center': list(center), 'radius': radius},
                'velocity': list(velocity),
            },
        ],
        'planner': {'robot_radius': robot_radius},
    }
    return parse_scenario(raw)


@pytest.mark.parametrize('method', PLANNER_METHODS)
def test_no_moving_obstacle_plans_exactly_as_the_paper(method):
    scenario = paper_scenario()
    assert predicted_scenario(scenario, HORIZON) is scenario
    a = plan(scenario, method)
    b = plan(scenario, method, prediction_horizon=HORIZON)
    assert np.array_equal(a.waypoints, b.waypoints)
    assert [e.to_dict() for e in a.local_minima] == [e.to_dict() for e in b.local_minima]


def test_the_sweep_holds_the_obstacle_over_the_horizon():
    scenario = _crossing()
    (swept,) = swept_obstacles(scenario, HORIZON)
    assert not swept.is_circle and swept.name == 'mover'
    for at in trajectory(scenario.obstacles[0], HORIZON, 0.05, scenario.field_size):
        angles = np.linspace(0.0, 2.0 * np.pi, 32, endpoint=False)
        rim = at.center + at.radius * np.column_stack([np.cos(angles), np.sin(angles)])
        assert (swept.signed_distance(rim) <= 1e-9).all()


# (verlet alone is trapped in front of the swept region: one convex obstacle met head-on,
# docs/planner.md; hybrid takes over from there.)
@pytest.mark.parametrize('method', ['hybrid', 'navigation'])
def test_prediction_moves_the_path_away_from_where_a_crossing_obstacle_will_be(method):
    scenario = _crossing()
    mover = scenario.obstacles[0]
    track = trajectory(mover, HORIZON, 0.05, scenario.field_size)
    snapshot = plan(scenario, method)
    predicted = plan(scenario, method, prediction_horizon=HORIZON)
    assert snapshot.success and predicted.success

    def closest(waypoints):
        a, b = waypoints[:-1], waypoints[1:]
        return min(
            float(source_clearances(scenario.with_obstacles((at,)), a, b)[:, 0].min())
            for at in track
        )

    # The snapshot's straight line runs through where the obstacle will be (y = 3 at
    # t = 3.6 s); the predicted path keeps the robot radius from it at every time.
    assert closest(snapshot.waypoints) < 0.0 + 1e-9
    assert closest(predicted.waypoints) > scenario.planner.robot_radius


def test_a_bounce_gives_a_second_piece():
    scenario = _crossing(velocity=(0.0, -0.8), center=(6.0, 1.0))  # into the south wall
    pieces = swept_obstacles(scenario, HORIZON)
    assert [p.name for p in pieces][:2] == ['mover', 'mover@1']
    # After the bounce the obstacle goes north again: the second piece reaches above.
    assert pieces[1].vertices[:, 1].max() > 2.0


def test_an_obstacle_heading_for_the_start_is_cut_before_it():
    scenario = _crossing(velocity=(-0.6, 0.0), center=(4.0, 3.0))
    pieces = swept_obstacles(scenario, HORIZON)
    keep = scenario.planner.robot_radius + scenario.planner.clearance_margin + END_ROOM
    for p in pieces:
        assert float(p.signed_distance(scenario.start)[0]) > keep
    result = plan(scenario, 'hybrid', prediction_horizon=HORIZON)
    assert result.success  # the start is not enclosed by the sweep


def test_static_obstacles_are_kept_as_they_are():
    scenario = _crossing()
    post = Obstacle('post', 2.0, center=np.array([9.0, 4.5]), radius=0.3)
    scenario = scenario.with_obstacles((post, *scenario.obstacles))
    out = swept_obstacles(scenario, HORIZON)
    assert out[0] is post and len(out) == 2


def test_time_along_the_path_keeps_a_plan_no_mover_comes_near_when_the_vehicle_is_there():
    from apf_planner.prediction import conflicts

    # A slow obstacle far ahead beside the line, moving away from it: the snapshot's
    # straight line never meets it at a time the vehicle is there.
    away = _crossing(velocity=(0.0, 0.3), center=(10.0, 4.5))
    snapshot = plan(away, 'hybrid')
    assert conflicts(away, snapshot.waypoints, HORIZON, 1.0) == set()
    timed = plan(away, 'hybrid', prediction_horizon=HORIZON, prediction_speed=1.0)
    assert np.array_equal(timed.waypoints, snapshot.waypoints)
    # This one reaches the line 2 m ahead of the start after about 3 s, when the vehicle
    # (at 1 m/s, 2 m along the path between 1.5 s and 4 s) may be there: it conflicts.
    crossing = _crossing(velocity=(0.0, 0.6), center=(3.5, 0.8))
    assert conflicts(crossing, plan(crossing, 'hybrid').waypoints, HORIZON, 1.0) == {'mover'}
    timed = plan(crossing, 'hybrid', prediction_horizon=HORIZON, prediction_speed=1.0)
    assert timed.success
    assert not np.array_equal(timed.waypoints, plan(crossing, 'hybrid').waypoints)


def test_a_mover_on_the_goal_now_does_not_block_it_when_it_will_have_left():
    """A mover on the goal (within the robot radius), leaving at 0.8 m/s, the vehicle
    11 m away: the snapshot cannot reach the goal, but with time along the path the mover
    is gone when the vehicle gets there, so the goal is planned to (it was kept where it
    is now and every plan failed until it had left)."""
    scenario = _crossing()
    mover = Obstacle('mover', 1.0, center=np.array([12.5, 3.45]), radius=0.4,
                     velocity=np.array([0.0, 0.8]))  # fmt: skip
    scenario = scenario.with_obstacles((mover,))  # 0.05 m from the goal
    assert not plan(scenario, 'hybrid').success
    pieces = swept_obstacles(scenario, HORIZON, speed=1.0)
    keep = scenario.planner.robot_radius + scenario.planner.clearance_margin
    assert all(float(p.signed_distance(scenario.goal)[0]) > keep for p in pieces)
    timed = plan(scenario, 'hybrid', prediction_horizon=HORIZON, prediction_speed=1.0)
    assert timed.success
    # Without time along the path (the whole horizon swept) it still stays where it is.
    assert not plan(scenario, 'hybrid', prediction_horizon=HORIZON).success


def _conflicts_one_sample_at_a_time(scenario, waypoints, horizon, speed):
    """conflicts() as it reads each moving obstacle: an Obstacle per sample of its track."""
    from apf_planner import prediction as p

    waypoints = np.atleast_2d(np.asarray(waypoints, dtype=float))
    seg = np.linalg.norm(np.diff(waypoints, axis=0), axis=1)
    arc = np.concatenate(([0.0], np.cumsum(seg)))
    spacing = max(p.CHECK_SPACING, arc[-1] / p.MAX_EVALUATION_CELLS)
    s = np.arange(0.0, arc[-1] + spacing, spacing).clip(max=arc[-1])
    points = np.column_stack([np.interp(s, arc, waypoints[:, k]) for k in range(2)])
    early, late = p._arrival_window(s, speed)
    reach = scenario.planner.robot_radius + p.CONFLICT_MARGIN
    out = set()
    for o in scenario.obstacles:
        if not o.is_moving:
            continue
        track = trajectory(o, horizon, p.SAMPLE_PERIOD, scenario.field_size, scenario.field_origin)
        for k, at in enumerate(track):
            when = (early <= k * p.SAMPLE_PERIOD) & (k * p.SAMPLE_PERIOD <= late)
            if when.any() and (at.signed_distance(points[when]) <= reach).any():
                out.add(o.name)
                break
    return out


def test_the_conflicts_of_moving_circles_are_those_of_their_tracks_sample_by_sample():
    from apf_planner.prediction import conflicts

    rng = np.random.default_rng(11)
    base = paper_scenario()
    found = 0
    for trial in range(60):
        movers = tuple(
            Obstacle(f'm{k}', 1.0, center=rng.uniform(0.0, 10.0, 2),
                     radius=float(rng.uniform(0.1, 0.8)), velocity=rng.uniform(-2.0, 2.0, 2),
                     vehicle=bool(k % 2))
            for k in range(6)
        )  # fmt: skip
        scenario = base.with_obstacles(base.obstacles + movers)
        path = np.cumsum(rng.uniform(-0.5, 1.0, (30, 2)), axis=0) + scenario.start
        horizon, speed = float(rng.uniform(0.5, 6.0)), float(rng.uniform(0.3, 2.0))
        want = _conflicts_one_sample_at_a_time(scenario, path, horizon, speed)
        assert conflicts(scenario, path, horizon, speed) == want, trial
        found += len(want)
    assert found > 20  # the fields have conflicts to find, and some without
