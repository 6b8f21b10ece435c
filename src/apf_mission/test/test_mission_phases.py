"""The runner's phases, each driven on its own: validate, then a mission that is stopped
before it launches anything (stop, report), and the start gate and flight loop ending at
once on a signal."""

import io
import json
import signal
import time

import pytest

from apf_mission import mission as mission_module
from apf_mission.mission import (
    Mission,
    MissionConfig,
    MissionConflictError,
    start_gate_spec,
    validate,
)
from apf_mission.mission_core import Outcome
from apf_world.scenario import ScenarioError


def test_validate_refuses_a_bad_scenario_and_an_existing_bag(tmp_path):
    bad = tmp_path / 'bad.yaml'
    bad.write_text('field: {size: [4, 4]}\nstart: [1, 1]\ngoal: [9, 1]\n')
    with pytest.raises(ScenarioError, match='goal'):
        validate(MissionConfig(scenario_path=bad))
    taken = tmp_path / 'taken.mcap'
    taken.write_bytes(b'')
    with pytest.raises(FileExistsError, match='never overwritten'):
        validate(MissionConfig(bag=taken))


def test_validate_settles_the_files_the_goal_and_the_commands(tmp_path):
    setup = validate(MissionConfig(bag=tmp_path / 'b.mcap'))
    assert setup.scenario.name == 'paper'
    assert setup.goal == [float(setup.scenario.goal[0]), float(setup.scenario.goal[1]),
                          float(setup.scenario.altitude)]  # fmt: skip
    assert setup.report_dir == tmp_path / 'b_report'
    assert set(setup.commands) == {'recorder', 'sim', 'planner', 'controller', 'monitor'}
    assert setup.commands['recorder'].package == 'apf_bag'
    assert setup.commands['planner'].remaps == {}  # the plan goes straight to `plan`
    assert setup.commands['sim'].params['scenario_file'] == setup.scenario_path
    assert setup.commands['monitor'].params['scenario_file'] == setup.scenario_path
    # The simulator's start gate waits for the recorder too, when recording.
    gate = setup.commands['sim'].params['start_gate']
    assert gate == start_gate_spec(True, 'apf_mission', True) and 'apf_recorder:quad/odom' in gate
    # Lockstep: the controller and the recorder have the planner's answers from the first.
    assert 'quad_controller:planner/sync' in gate and 'apf_recorder:planner/sync' in gate
    assert 'planner/sync' not in start_gate_spec(True, 'apf_mission')
    for node in ('sim', 'planner', 'controller'):
        assert setup.commands[node].params['replan_sync'] is True
    assert gate.endswith('apf_mission:quad/odom apf_mission:plan')  # the runner's monitor
    assert 'apf_recorder' not in start_gate_spec(False)
    assert 'quad_controller:plan' in gate and 'mission_monitor:quad/odom' in gate


def quiet_mission(tmp_path, **config):
    config = MissionConfig(
        bag=tmp_path / 'm.mcap', record=False, check_graph=False, quiet=True, **config
    )
    return Mission(validate(config))


def test_a_mission_stopped_before_launch_reports_and_starts_nothing(tmp_path):
    mission = quiet_mission(tmp_path)
    mission.judge.interrupt('stopped by test')
    mission.stop()
    mission.stop()  # idempotent: the monitor is already shut down
    result = mission.report()
    assert result.outcome is Outcome.INTERRUPTED and result.reason == 'stopped by test'
    assert result.node_exit_codes == {} and result.bag is None and not result.bag_finalized
    report = json.loads((tmp_path / 'm_report' / 'report.json').read_text())
    assert report['outcome'] == 'interrupted' and report['exit_code'] == result.exit_code


def test_on_a_signal_the_start_gate_phase_and_the_flight_end_at_once(tmp_path):
    mission = quiet_mission(tmp_path)
    try:
        mission.interrupt.signum = signal.SIGINT  # as the handler would set it
        assert mission.stopped()
        mission.start_gate()  # returns at once: nothing to wait for
        assert mission.judge.sim_time is None
        mission.fly()
        assert mission.judge.verdict(0.0).reason == 'stopped by SIGINT'
    finally:
        mission.stop()
    assert mission.report().outcome is Outcome.INTERRUPTED


def node_names(mission) -> list[str]:
    mission.executor.spin_once(timeout_sec=0.05)
    return mission.monitor.node.get_node_names()


def test_held_nodes_join_the_graph_only_when_released(tmp_path):
    mission = quiet_mission(tmp_path)
    try:
        mission._start_held()
        monitor = mission._held['monitor']
        deadline = time.monotonic() + 3.0  # its imports are done well within this
        while time.monotonic() < deadline:
            assert 'mission_monitor' not in node_names(mission)
            assert monitor.poll() is None
        mission.launch()
        assert not mission._held and monitor in mission.flight
        deadline = time.monotonic() + 30.0
        while 'mission_monitor' not in node_names(mission) and time.monotonic() < deadline:
            pass
        assert 'mission_monitor' in node_names(mission)
    finally:
        mission.judge.interrupt('stopped by test')
        mission.stop()
    assert mission.codes['mission_monitor'] == 0


def test_a_refused_mission_ends_its_held_nodes_before_they_join(tmp_path, monkeypatch):
    monkeypatch.setattr(mission_module, 'domain_lock', lambda domain: io.StringIO())
    monkeypatch.setattr(
        mission_module,
        'graph_conflict',
        lambda *args, **kwargs: 'quad_sim already running in test',
    )
    mission = Mission(validate(MissionConfig(bag=tmp_path / 'm.mcap', quiet=True)))
    processes = []
    start_held = mission._start_held

    def start_and_keep() -> None:
        start_held()
        processes.extend(mission._held.values())

    mission._start_held = start_and_keep
    with pytest.raises(MissionConflictError, match='already running in test'):
        mission.check_graph()
    assert {p.name for p in processes} == {
        'apf_planner', 'quad_sim', 'quad_controller', 'mission_monitor', 'apf_record'
    }  # fmt: skip
    assert [p.poll() for p in processes] == [0] * 5  # each ended itself, never joined
    assert not (tmp_path / 'm.mcap').exists() and not (tmp_path / 'm_report').exists()


def test_the_look_at_the_graph_lasts_until_the_held_nodes_are_ready(tmp_path, monkeypatch):
    monkeypatch.setattr(mission_module, 'domain_lock', lambda domain: io.StringIO())
    mission = Mission(validate(MissionConfig(bag=tmp_path / 'm.mcap', quiet=True)))
    try:
        started = time.monotonic()
        mission.check_graph()  # nothing else in this test's domain: no conflict
        assert time.monotonic() - started >= mission_module.GRAPH_WAIT
        held = list(mission._held.values())
        assert len(held) == 5 and all(p.ready.is_set() for p in held)
        assert [p.poll() for p in held] == [None] * 5  # waiting, not on the graph
        assert not set(node_names(mission)) & {p.name for p in held}
    finally:
        mission._discard_held()
        mission.judge.interrupt('stopped by test')
        mission.stop()
    assert [p.poll() for p in held] == [0] * 5
