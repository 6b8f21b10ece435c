"""Path generation: plain trapped where the Verlet heuristic escapes; safety properties."""

import numpy as np
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

from apf_planner.field import field_from_scenario
from apf_planner.planner import _check_path, plan
from apf_planner.scenario import ScenarioError, paper_scenario, parse_scenario


def test_plain_is_trapped_where_verlet_escapes():
    scenario = paper_scenario()
    plain = plan(scenario, 'plain')
    verlet = plan(scenario, 'verlet')
    assert plain.status == 'trapped' and not plain.reached
    assert plain.failure_point is not None
    assert verlet.success and verlet.status == 'reached'
    assert np.linalg.norm(verlet.waypoints[-1] - scenario.goal) <= scenario.planner.goal_tolerance
    assert verlet.min_clearance_m > 0.0


def test_detection_at_a_predicted_point_before_the_stall():
    scenario = paper_scenario()
    plain = plan(scenario, 'plain')
    verlet = plan(scenario, 'verlet')
    first = verlet.local_minima[0]
    assert first.detected_by == 'prediction'
    # The first event comes before plain's stall, and the path up to it is the same.
    assert first.iteration < plain.iterations
    np.testing.assert_allclose(
        verlet.waypoints[: first.iteration], plain.waypoints[: first.iteration]
    )
    # The predicted point is ahead of the current position (eq. 13 extrapolates).
    assert np.linalg.norm(np.subtract(first.predicted, first.position)) > 0.0
    # Detected well before plain's stall point.
    assert np.linalg.norm(np.subtract(first.position, plain.failure_point)) > 0.02
    # The paper's record: a distance to each obstacle and the neglected ones.
    assert set(first.distances_m) == {'left', 'center', 'right'}
    assert first.neglected and set(first.neglected) <= set(first.distances_m)
    # Farthest acting obstacle (left and center both act, center is farther).
    assert first.neglected == ['center']
    assert len(verlet.local_minima) == 2
    assert all(e.detected_by == 'prediction' for e in verlet.local_minima)


def test_planning_is_deterministic():
    scenario = paper_scenario()
    a, b = plan(scenario, 'verlet'), plan(scenario, 'verlet')
    np.testing.assert_array_equal(a.waypoints, b.waypoints)
    assert [e.to_dict() for e in a.local_minima] == [e.to_dict() for e in b.local_minima]


def test_json_contract_keys():
    out = plan(paper_scenario(), 'verlet').to_dict()
    for key in (
        'reached',
        'collided',
        'path_length_m',
        'waypoints',
        'local_minima',
        'iterations',
        'plan_time_s',
        'min_clearance_m',
    ):
        assert key in out
    event = out['local_minima'][0]
    assert {'predicted', 'position', 'distances_m', 'neglected'} <= set(event)
    length = np.linalg.norm(np.diff(np.array(out['waypoints']), axis=0), axis=1).sum()
    assert abs(length - out['path_length_m']) < 1e-2


def test_path_check_reports_where_it_enters():
    fld = field_from_scenario(paper_scenario())
    # Straight through 'left' (centre [3.04, 3.62], radius 0.54).
    path = np.array([[1.5, 3.62], [3.04, 3.62]])
    collided, clearance, hit = _check_path(fld, path)
    assert collided and clearance < 0.0
    _, point, name = hit
    assert name == 'left'
    assert abs(np.linalg.norm(point - [3.04, 3.62]) - 0.54) < 0.02
    out = _check_path(fld, np.array([[1.0, 1.0], [1.0, 6.5]]))
    assert out[0] and out[2][2] == 'wall_north'


def test_goal_within_an_obstacles_influence_is_reached_by_verlet():
    raw = {
        'field': {'size': [8.0, 4.0]},
        'start': [1.0, 2.0],
        'goal': [6.0, 2.0],
        'obstacles': [{'circle': {'center': [6.6, 2.0], 'radius': 0.35}, 'repulsive_gain': 5.0}],
    }
    scenario = parse_scenario(raw)
    assert not plan(scenario, 'plain').reached
    assert plan(scenario, 'verlet').success


circle = st.builds(
    lambda x, y, r, g: {'circle': {'center': [x, y], 'radius': r}, 'repulsive_gain': g},
    st.floats(1.0, 13.0),
    st.floats(0.8, 5.2),
    st.floats(0.2, 1.0),
    st.floats(0.1, 10.0),
)
box = st.builds(
    lambda x, y, w, h, g: {
        'polygon': [[x, y], [x + w, y], [x + w, y + h], [x, y + h]],
        'repulsive_gain': g,
    },
    st.floats(1.0, 12.0),
    st.floats(0.5, 5.0),
    st.floats(0.2, 2.0),
    st.floats(0.2, 2.0),
    st.floats(0.1, 10.0),
)


def dense_inside(scenario, waypoints):
    seg = np.diff(waypoints, axis=0)
    t = np.linspace(0.0, 1.0, 11)[:-1]
    samples = (waypoints[:-1, None, :] + t[None, :, None] * seg[:, None, :]).reshape(-1, 2)
    samples = np.vstack([samples, waypoints[-1:]])
    lx, ly = scenario.field_size
    out = ~((samples > 0).all(axis=1) & (samples[:, 0] < lx) & (samples[:, 1] < ly))
    for o in scenario.obstacles:
        out |= o.signed_distance(samples) <= 0.0
    return out.any()


@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.filter_too_much])
@given(
    obstacles=st.lists(st.one_of(circle, box), min_size=1, max_size=5),
    start=st.tuples(st.floats(0.3, 3.0), st.floats(0.3, 5.7)),
    goal=st.tuples(st.floats(10.0, 13.7), st.floats(0.3, 5.7)),
    method=st.sampled_from(['plain', 'verlet']),
)
def test_no_returned_success_enters_an_obstacle_or_leaves(obstacles, start, goal, method):
    raw = {
        'field': {'size': [14.0, 6.0]},
        'start': list(start),
        'goal': list(goal),
        'obstacles': obstacles,
    }
    try:
        scenario = parse_scenario(raw)
    except ScenarioError:
        event('refused')
        return  # start or goal inside an obstacle: refused, nothing to plan
    result = plan(scenario, method)
    event(result.status)
    if result.success:
        assert not dense_inside(scenario, result.waypoints)
        assert result.min_clearance_m > 0.0
    else:
        assert result.failure and result.failure_point is not None
        assert not (result.reached and result.collided)
