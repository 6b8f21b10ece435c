"""Replanning in flight, with every node running: (2) a new goal_pose, (3) a moving obstacle."""

import numpy as np
import pytest
from ros_helpers import scenario_path

from apf_mission.mission import MissionConfig, run_mission
from apf_mission.mission_core import GoalCriteria, Limits, Outcome
from quad_model.vehicle import load_vehicle_params, vehicle_radius

pytestmark = pytest.mark.ros


def logs(result) -> str:
    return '\n'.join(
        f'--- {p.name}\n{p.read_text()[-3000:]}'
        for p in sorted((result.report_dir / 'logs').glob('*.log'))
    )


def test_a_new_goal_pose_mid_flight_is_replanned_and_reached(tmp_path):
    new_goal = (4.5, 1.0)
    sent: dict[str, float] = {}

    def change_goal(monitor, _processes) -> None:
        t = monitor.judge.sim_time
        if 'at' not in sent and monitor.plans and t is not None and t >= 1.0:
            monitor.publish_goal(*new_goal)
            sent['at'] = t
            sent['plans_before'] = len(monitor.plans)

    result = run_mission(
        MissionConfig(
            scenario_path=scenario_path('small'),
            bag=tmp_path / 'goal.mcap',
            record=False,
            quiet=True,
            on_tick=change_goal,
            # Paced at real time: unpaced, the whole flight can pass within one stall of
            # this process on a loaded machine (8 s of sim time in 0.7 s of wall time),
            # and the old goal is reached before the new one is sent.
            real_time_factor=1.0,
            limits=Limits(sim_time=60.0, wall_time=240.0),
        )
    )
    assert 'at' in sent, 'the flight ended before the goal could be changed'
    assert result.outcome is Outcome.REACHED, f'{result.reason}\n{logs(result)}'
    assert result.goal == [4.5, 1.0, 1.0]
    final = np.asarray(result.final_position)
    assert np.linalg.norm(final - [4.5, 1.0, 1.0]) <= GoalCriteria().tolerance
    # Far from the scenario's own goal: it really went to the new one.
    assert np.linalg.norm(final[:2] - [5.0, 3.0]) > 1.5
    assert len(result.plans) > sent['plans_before'], 'no new plan after the new goal'
    last = result.plans[-1].waypoints
    assert np.linalg.norm(last[-1, :2] - new_goal) <= 0.25
    assert result.sim_time > sent['at'] + 1.0
    assert not any(s.get('collided') for s in result.statuses)


def test_a_moving_obstacle_forces_a_replan_and_the_flight_stays_collision_free(tmp_path):
    result = run_mission(
        MissionConfig(
            scenario_path=scenario_path('moving'),
            bag=tmp_path / 'moving.mcap',
            plots=False,
            quiet=True,
            limits=Limits(sim_time=60.0, wall_time=240.0),
        )
    )
    assert result.outcome is Outcome.REACHED, f'{result.reason}\n{logs(result)}'
    assert not any(s.get('collided') for s in result.statuses)
    assert len(result.plans) >= 2, 'the planner never replanned for the moving obstacle'
    first, last = result.plans[0].waypoints, result.plans[-1].waypoints
    # The first plan bends above the drifter; once it has drifted away, the plans
    # straighten: the planner used the obstacle's new positions.
    assert first[:, 1].max() > 2.1
    assert last[:, 1].max() < first[:, 1].max() - 0.05
    assert np.linalg.norm(last[-1, :2] - [7.0, 2.0]) <= 0.25
    a = result.analysis
    assert a is not None, result.analysis_error
    assert a['collided'] is False
    # The vehicle's centre against the obstacles where they were at each moment
    # (world/obstacles): farther than the vehicle's own radius.
    assert a['min_clearance_m'] > vehicle_radius(load_vehicle_params(''))
