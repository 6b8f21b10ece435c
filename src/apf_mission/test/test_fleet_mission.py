"""A fleet's mission without a flight: the node commands of a 2-vehicle scenario
(namespaces, start gate, per-vehicle parameters), the whole mission's verdict from the
vehicles', the progress line and the report's rows."""

from __future__ import annotations

import io
import json
from pathlib import Path

import numpy as np
import pytest
import yaml

from apf_mission.mission import (
    Mission,
    MissionConfig,
    MissionResult,
    VehicleResult,
    format_report,
    node_commands,
    start_gate_spec,
    validate,
)
from apf_mission.mission_core import (
    FleetJudge,
    FleetProgress,
    Limits,
    MissionJudge,
    Outcome,
    Verdict,
    fleet_verdict,
    format_fleet_progress,
)
from apf_world.scenario import load_scenario

FLEET = {
    'name': 'swap',
    'field': {'size': [14.0, 6.0]},
    'altitude': 1.0,
    'vehicles': [
        {'name': 'uav1', 'start': [1.0, 1.0], 'goal': [13.0, 5.0], 'vehicle_file': 'heavy.yaml'},
        {
            'name': 'uav2',
            'start': [13.0, 5.0],
            'goal': [1.0, 1.0],
            'parameters': {'controller': {'max_speed': 1.0}, 'monitor': {'hold_time': 2.0}},
        },
    ],
    'obstacles': [{'name': 'a', 'circle': {'center': [7.0, 3.0], 'radius': 0.8}}],
}


@pytest.fixture
def fleet_file(tmp_path) -> Path:
    path = tmp_path / 'swap.yaml'
    path.write_text(yaml.safe_dump(FLEET))
    (tmp_path / 'heavy.yaml').write_text('mass: 1.0\n')
    return path


def commands_of(fleet_file, **config):
    scenario = load_scenario(fleet_file)
    config = MissionConfig(**config)
    return node_commands(config, str(fleet_file), fleet_file.with_name('b.mcap'), scenario)


def test_each_role_is_one_process_hosting_every_vehicle_s_node_in_its_namespace(fleet_file):
    commands = commands_of(fleet_file)
    assert list(commands) == ['sim', 'controller', 'planner', 'monitor', 'recorder']
    assert commands['sim'].namespace == commands['recorder'].namespace == ''  # one simulator
    argv = commands['sim'].argv('/bin/quad_sim_node')
    assert not any(a.startswith('__ns:=') for a in argv)
    for key, node, executable in (
        ('planner', 'apf_planner', 'apf_planner_node'),
        ('controller', 'quad_controller', 'quad_controller_node'),
        ('monitor', 'mission_monitor', 'mission_monitor_node'),
    ):
        cmd = commands[key]
        assert cmd.namespace == '' and cmd.name == node
        # The graph keeps a node per vehicle, named as a process per vehicle named it.
        assert cmd.node_names == [f'uav1/{node}', f'uav2/{node}']
        argv = cmd.argv(f'/bin/{executable}')
        assert not any(a.startswith('__ns:=') for a in argv)
        ros = argv.index('--ros-args')
        hosts = [argv[i + 1] for i, a in enumerate(argv[:ros]) if a == '--node']
        assert hosts == ['/uav1', '/uav2']
        assert f'scenario_file:={fleet_file}' in argv[ros:]  # shared: once, for every node
        for params in cmd.node_params().values():
            assert params['scenario_file'] == str(fleet_file)


def test_a_vehicle_s_file_and_parameters_go_over_the_mission_s(fleet_file):
    commands = commands_of(
        fleet_file,
        vehicle_file='/mission.yaml',
        node_params={'controller': {'max_speed': 2.0, 'control_rate': 40.0}},
    )
    controllers = commands['controller'].node_params()
    uav1, uav2 = controllers['uav1/quad_controller'], controllers['uav2/quad_controller']
    assert uav1['vehicle_file'] == str(fleet_file.with_name('heavy.yaml'))
    assert uav2['vehicle_file'] == '/mission.yaml'  # none of its own
    assert commands['sim'].params['vehicle_file'] == '/mission.yaml'
    assert uav1['max_speed'] == 2.0 and uav2['max_speed'] == 1.0
    assert uav1['control_rate'] == uav2['control_rate'] == 40.0
    # What differs is the vehicle's own, after its --node; what all share on -p once.
    argv = commands['controller'].argv('/bin/quad_controller_node')
    ros = argv.index('--ros-args')
    own = argv[argv.index('/uav1') + 1 : argv.index('/uav2') - 1]
    assert 'max_speed:=2.0' in own and 'max_speed:=1.0' in argv[argv.index('/uav2') : ros]
    assert '-p' in argv[ros:] and 'control_rate:=40.0' in argv[ros:]
    monitors = commands['monitor'].node_params()
    assert monitors['uav2/mission_monitor']['hold_time'] == 2.0
    hold = MissionConfig().criteria.hold_time
    assert monitors['uav1/mission_monitor']['hold_time'] == hold
    planners = commands['planner'].node_params()
    assert 'max_speed' not in planners['uav2/apf_planner']  # only its controller's
    # Each planner predicts its own vehicle at its controller's speed limit.
    assert planners['uav1/apf_planner']['prediction_speed'] == 2.0
    assert planners['uav2/apf_planner']['prediction_speed'] == 1.0


def test_the_start_gate_lists_every_vehicle_s_nodes_and_flight_topics(fleet_file):
    gate = commands_of(fleet_file)['sim'].params['start_gate'].split()
    # "*/" stands for every vehicle (the simulator expands it: quad_sim's tests).
    for entry in (
        '*/quad_controller:*/quad/odom',
        '*/quad_controller:*/plan',
        '*/quad_controller:*/planner/sync',
        '*/apf_planner:*/world/obstacles',
        '*/mission_monitor:*/quad/status',
        '*/apf_mission:*/quad/odom',  # the runner's watcher of each vehicle
    ):
        assert entry in gate
    for topic in ('quad/odom', 'quad/rotor_speed_cmd', 'mission/status', 'planner/sync'):
        assert f'apf_recorder:*/{topic}' in gate
    assert gate.count('apf_recorder:/clock') == 1 and 'apf_recorder:world/obstacles' in gate
    assert not any(entry.split(':')[0] in ('quad_controller', 'apf_planner') for entry in gate)
    # The same line for 2 vehicles or 64: far below a parameter value's 10,000 characters.
    many = start_gate_spec(True, 'apf_mission', True, [f'uav{i}' for i in range(64)])
    assert many == ' '.join(gate) and len(many) < 2000
    # One vehicle: the gate of today (no namespaces, no root world entry of its own).
    assert start_gate_spec(True, 'apf_mission', True) == start_gate_spec(
        True, 'apf_mission', True, ('',)
    )
    assert 'uav' not in start_gate_spec(True, 'apf_mission', True)
    assert '*' not in start_gate_spec(True, 'apf_mission', True)


def test_validate_builds_the_fleet_s_commands_and_checks_its_vehicles_parameters(
    fleet_file, tmp_path
):
    setup = validate(MissionConfig(scenario_path=fleet_file, bag=tmp_path / 'f.mcap'))
    assert (
        setup.scenario.is_fleet
        and 'uav2/quad_controller' in setup.commands['controller'].node_names
    )
    bad = dict(FLEET, vehicles=[FLEET['vehicles'][0], {**FLEET['vehicles'][1]}])
    bad['vehicles'][1] = {**bad['vehicles'][1], 'parameters': {'controller': {'no_such': 1}}}
    path = tmp_path / 'bad.yaml'
    path.write_text(yaml.safe_dump(bad))
    from apf_mission.mission import NodeParameterError

    with pytest.raises(NodeParameterError, match='no_such'):
        validate(MissionConfig(scenario_path=path, bag=tmp_path / 'g.mcap'))


# -- the verdict ---------------------------------------------------------------------------

REACHED = Verdict(Outcome.REACHED, 'at the goal', 20.0)
COLLIDED = Verdict(Outcome.COLLIDED, 'collision with uav1 (vehicle)', 12.0)
TIMEOUT = Verdict(Outcome.TIMEOUT, 'sim-time limit', 120.0)
DIED = Verdict(Outcome.NODE_FAILED, 'uav2/apf_planner exited with status 1', 5.0)


@pytest.mark.parametrize(
    ('vehicles', 'failure', 'outcome'),
    [
        ({'uav1': REACHED, 'uav2': REACHED}, None, Outcome.REACHED),
        ({'uav1': REACHED, 'uav2': COLLIDED}, None, Outcome.COLLIDED),
        ({'uav1': TIMEOUT, 'uav2': COLLIDED}, None, Outcome.COLLIDED),
        ({'uav1': REACHED, 'uav2': TIMEOUT}, None, Outcome.TIMEOUT),
        ({'uav1': REACHED, 'uav2': None}, None, None),  # uav2 still flying
        ({'uav1': COLLIDED, 'uav2': None}, None, None),  # the others fly on to their verdicts
        ({'uav1': REACHED, 'uav2': None}, DIED, Outcome.NODE_FAILED),
        ({'uav1': COLLIDED, 'uav2': None}, DIED, Outcome.COLLIDED),  # settled already
        ({'uav1': REACHED, 'uav2': DIED}, None, Outcome.NODE_FAILED),  # a vehicle's watchdog
    ],
)
def test_the_whole_mission_s_verdict(vehicles, failure, outcome):
    verdict = fleet_verdict(vehicles, failure)
    assert (None if verdict is None else verdict.outcome) is outcome


def test_the_whole_verdict_says_which_vehicles_and_when():
    verdict = fleet_verdict({'uav1': REACHED, 'uav2': COLLIDED, 'uav3': COLLIDED})
    assert verdict.reason.count('collision with uav1') == 2 and 'uav2 (' in verdict.reason
    assert verdict.sim_time == 20.0  # the last vehicle's verdict
    reached = fleet_verdict({'uav1': REACHED, 'uav2': REACHED})
    assert reached.reason == 'all 2 vehicles reached their goals'
    assert 'uav2' in fleet_verdict({'uav1': REACHED, 'uav2': DIED}).reason


def judge_of(goal):
    return MissionJudge([*goal, 1.0], limits=Limits(startup=1e9, stall=1e9), external=True)


class Status:
    """What MissionJudge.on_mission_status reads of a monitor node's status."""

    def __init__(self, phase, reason='', verdict_time_s=None):
        self.phase, self.reason, self.verdict_time_s = phase, reason, verdict_time_s
        self.goal = None
        self.terminal = phase in ('reached', 'collided', 'timed_out')


def test_the_fleet_judge_waits_for_every_vehicle_and_its_verdict_sticks():
    judges = {'uav1': judge_of((13.0, 5.0)), 'uav2': judge_of((1.0, 1.0))}
    fleet = FleetJudge(judges)
    assert fleet.verdict(0.0) is None and fleet.sim_time is None
    judges['uav1'].on_odometry(3.0, [1.0, 1.0, 1.0], 0.5, 1.0)
    judges['uav2'].on_odometry(3.02, [13.0, 5.0, 1.0], 0.5, 1.0)
    assert fleet.sim_time == 3.02
    judges['uav1'].on_mission_status(Status('reached', 'hovering at the goal', 9.0))
    assert fleet.verdict(1.0) is None
    assert fleet.counts(1.0) == {Outcome.REACHED: 1, None: 1}
    judges['uav2'].on_status({'collided': True, 'object': 'uav1', 'kind': 'vehicle'})
    verdict = fleet.verdict(2.0)
    assert verdict.outcome is Outcome.COLLIDED and 'uav2' in verdict.reason
    fleet.interrupt('stopped by SIGINT')  # after the verdict: changes nothing
    assert fleet.verdict(3.0) is verdict
    assert fleet.goal.tolist() == [13.0, 5.0, 1.0] and fleet.position is None


def test_a_node_that_dies_ends_the_fleet_s_mission():
    fleet = FleetJudge({'uav1': judge_of((1.0, 1.0)), 'uav2': judge_of((2.0, 2.0))})
    fleet.on_process_exit('uav2/apf_planner', 1, 'bad plan')
    verdict = fleet.verdict(0.0)
    assert verdict.outcome is Outcome.NODE_FAILED and 'uav2/apf_planner' in verdict.reason


def test_the_progress_line_counts_the_fleet():
    line = format_fleet_progress(FleetProgress(12.3, 3, 1, 1, 0, 9.84))
    assert line == 't   12.30 s | 3 vehicles: 1 reached, 1 flying, 1 collided |   9.8x real time'
    assert 'timed out' not in line
    assert '--.--' in format_fleet_progress(FleetProgress(None, 2, 0, 0, 0, None))


# -- the report ----------------------------------------------------------------------------


def fleet_result(fleet_file, analysis=None) -> MissionResult:
    scenario = load_scenario(fleet_file)
    near = {
        'vehicles': ['uav1', 'uav2'],
        'distance_m': 0.9,
        'clearance_m': 0.2568,
        'time_s': 7.5,
    }
    vehicles = [
        VehicleResult(
            'uav1',
            Outcome.REACHED,
            'hovering at the goal',
            [13.0, 5.0, 1.0],
            [13.05, 5.0, 1.0],
            19.0,
            odometry=[(0.0, np.array([1.0, 1.0, 1.0])), (19.0, np.array([13.0, 5.0, 1.0]))],
            closest_vehicle={**near, 'other': 'uav2'},
        ),
        VehicleResult(
            'uav2',
            Outcome.TIMEOUT,
            'sim-time limit of 120 s passed',
            [1.0, 1.0, 1.0],
            [4.0, 5.0, 1.0],
            120.0,
            # The bag's figures win: the goal error at its verdict, not at the end.
            analysis={
                'flown_path_length_m': 15.5,
                'flight_time_s': 120.0,
                'final_goal_error_m': 4.5,
            },
            closest_vehicle={**near, 'other': 'uav1'},
        ),
    ]
    return MissionResult(
        outcome=Outcome.TIMEOUT,
        reason='not reached: uav2 (sim-time limit of 120 s passed)',
        scenario=scenario,
        sim_time=120.0,
        wall_time=30.0,
        real_time_factor=4.0,
        final_position=None,
        goal=[13.0, 5.0, 1.0],
        bag=None,
        bag_finalized=False,
        report_dir=Path('bags/x_report'),
        analysis=analysis,
        analysis_error=None,
        plots=[],
        plans=[],
        events=[],
        statuses=[],
        node_exit_codes={},
        vehicles=vehicles,
    )


def test_the_report_has_one_row_per_vehicle_and_the_whole_mission_line(fleet_file):
    result = fleet_result(fleet_file)
    lines = format_report(result).splitlines()
    assert lines[0] == (
        '== mission swap (2 vehicles): TIMEOUT (not reached: uav2 (sim-time limit of 120 s '
        'passed))'
    )
    rows = {line.split()[0]: line for line in lines if line.startswith('  uav')}
    assert rows['uav1'].split()[:5] == ['uav1', 'REACHED', '0.050', 'm', '12.65']
    assert rows['uav1'].endswith('0.257 m to uav2 at t = 7.50 s')
    assert rows['uav2'].split()[:8] == [
        'uav2',
        'TIMEOUT',
        '4.500',
        'm',
        '15.50',
        'm',
        '120.00',
        's',
    ]
    assert rows['uav2'].endswith('0.257 m to uav1 at t = 7.50 s')
    closest = next(line for line in lines if line.startswith('  closest approach'))
    assert '0.257 m between uav1 and uav2' in closest and 'sampled odometry' in closest
    assert any(line.startswith('  uav2:') and 'sim-time limit' in line for line in lines)
    assert result.exit_code == 1
    summary = result.summary()
    assert [v['name'] for v in summary['vehicles']] == ['uav1', 'uav2']
    assert summary['vehicles'][1]['outcome'] == 'timeout'
    assert summary['vehicles'][0]['closest_vehicle']['other'] == 'uav2'
    json.dumps(summary)  # report.json can hold it


def test_the_report_takes_the_fleet_s_closest_approach_from_the_bag(fleet_file):
    pair = {'vehicles': ['uav1', 'uav2'], 'distance_m': 1.0, 'clearance_m': 0.3568, 'time_s': 8.0}
    result = fleet_result(fleet_file, analysis={'fleet': {'closest_approach': pair}})
    closest = next(
        line for line in format_report(result).splitlines() if 'closest approach' in line
    )
    assert '0.357 m between uav1 and uav2' in closest and 'sampled' not in closest
    assert result.summary()['fleet'] == {'closest_approach': pair}


def test_a_fleet_mission_stopped_before_launch_reports_every_vehicle(fleet_file, tmp_path):
    out = io.StringIO()
    config = MissionConfig(
        scenario_path=fleet_file, bag=tmp_path / 'm.mcap', record=False, check_graph=False,
        out=out,
    )  # fmt: skip
    mission = Mission(validate(config))
    assert sorted(mission.monitors) == ['uav1', 'uav2']
    assert [m.node.get_namespace() for m in mission.monitors.values()] == ['/uav1', '/uav2']
    assert mission.progress_line().startswith('t   --.-- s | 2 vehicles: 0 reached, 2 flying')
    mission.judge.interrupt('stopped by test')
    mission.stop()
    result = mission.report()
    assert result.outcome is Outcome.INTERRUPTED and result.exit_code == 130
    assert [(v.name, v.outcome) for v in result.vehicles] == [('uav1', None), ('uav2', None)]
    report = json.loads((tmp_path / 'm_report' / 'report.json').read_text())
    assert [v['outcome'] for v in report['vehicles']] == [None, None]
    text = format_report(result)
    assert 'uav1         FLYING' in text and 'closest approach' in text
    assert 'uav1:' not in text  # FLYING says it: no reason line


# -- mission.launch.py (launch and launch_ros are not in the virtual environment: stand-ins
# that record what the launch file builds) ----------------------------------------------


class _Recorded:
    def __init__(self, *args, **kwargs):
        self.args, self.kwargs = args, kwargs


class _Logger:
    def __init__(self, name, lines):
        self.name, self.lines = name, lines

    def info(self, text):
        self.lines.append(('info', text))

    def error(self, text):
        self.lines.append(('error', text))


def load_launch_file(monkeypatch, arguments: dict[str, str], lines: list | None = None):
    """The launch file over stand-ins; ``lines``: where its logger's lines go."""
    import importlib.util
    import sys
    import types

    class LaunchConfiguration:
        def __init__(self, name):
            self.name = name

        def perform(self, _context):
            return arguments.get(self.name, '')

    lines = [] if lines is None else lines

    modules = {
        'launch': {'LaunchDescription': _Recorded},
        'launch.actions': {
            name: type(name, (_Recorded,), {})
            for name in (
                'DeclareLaunchArgument',
                'EmitEvent',
                'LogInfo',
                'OpaqueFunction',
                'RegisterEventHandler',
                'SetEnvironmentVariable',
            )
        },
        'launch.event_handlers': {
            name: type(name, (_Recorded,), {})
            for name in ('OnProcessExit', 'OnProcessIO', 'OnShutdown')
        },
        'launch.events': {'Shutdown': type('Shutdown', (_Recorded,), {})},
        'launch.logging': {'get_logger': lambda name: _Logger(name, lines)},
        'launch.substitutions': {'LaunchConfiguration': LaunchConfiguration},
        'launch_ros': {},
        'launch_ros.actions': {'Node': type('Node', (_Recorded,), {})},
    }
    for name, members in modules.items():
        module = types.ModuleType(name)
        module.__dict__.update(members)
        monkeypatch.setitem(sys.modules, name, module)
    path = Path(__file__).parents[1] / 'launch' / 'mission.launch.py'
    spec = importlib.util.spec_from_file_location('mission_launch_file', path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


class _Event:
    def __init__(self, returncode=None, text=b'', due_to_sigint=False):
        self.returncode, self.text, self.due_to_sigint = returncode, text, due_to_sigint


def _handlers(actions, kind):
    """The launch file's handlers of one kind, by the name of the node they watch."""
    nodes = {id(a): a for a in actions if type(a).__name__ == 'Node'}
    found = {}
    for action in actions:
        if type(action).__name__ != 'RegisterEventHandler':
            continue
        handler = action.args[0]
        if type(handler).__name__ != kind:
            continue
        node = nodes.get(id(handler.kwargs.get('target_action')))
        key = None if node is None else (node.kwargs['namespace'], node.kwargs['executable'])
        found[key] = handler.kwargs
    return found


def test_the_launch_file_starts_a_fleet_and_ends_at_the_last_verdict(fleet_file, monkeypatch):
    bag = fleet_file.with_name('l.mcap')
    lines = []
    launch = load_launch_file(
        monkeypatch, {'scenario': str(fleet_file), 'bag': str(bag), 'record': 'true',
                      'use_lockstep': 'true', 'rate': '0.0'}, lines,
    )  # fmt: skip
    actions = launch._nodes(None)
    nodes = [a.kwargs for a in actions if type(a).__name__ == 'Node']
    spaces = sorted((n['executable'], n['namespace']) for n in nodes)
    hosts = ('apf_planner_node', 'quad_controller_node', 'mission_monitor_node')
    # No namespace at all (None), not '': launch_ros makes '' a process-wide `-r __ns:=/`,
    # which overrides every hosted node's --node /uavN.
    assert spaces == sorted(
        [('quad_sim_node', None), ('apf_record', None)] + [(e, None) for e in hosts]
    )
    # The processes apf_mission starts: one per role, every vehicle's node in each.
    setup = validate(MissionConfig(scenario_path=fleet_file, bag=bag.with_name('v.mcap')))
    for n in nodes:
        if n['executable'] in hosts:
            (command,) = [c for c in setup.commands.values() if c.executable == n['executable']]
            assert n['arguments'] == command.own_args()
            assert [a for a in n['arguments'] if a.startswith('/uav')] == ['/uav1', '/uav2']
    monitors = [n for n in nodes if n['executable'] == 'mission_monitor_node']
    assert all(n['parameters'][0]['exit_on_verdict'] is True for n in monitors)
    # Every node's output and exit are watched: any of them can end the launch.
    exits, outputs = _handlers(actions, 'OnProcessExit'), _handlers(actions, 'OnProcessIO')
    assert (
        sorted(exits)
        == sorted(outputs)
        == sorted((n['namespace'], n['executable']) for n in nodes)
    )
    assert len(_handlers(actions, 'OnShutdown')) == 1
    monitor = (None, 'mission_monitor_node')
    outputs[monitor]['on_stderr'](
        _Event(text=b'[INFO] [uav1.mission_monitor]: mission reached: h\n')
    )
    outputs[monitor]['on_stderr'](
        _Event(text=b'[ERROR] [uav2.mission_monitor]: mission collided: with uav1\n')
    )
    (stop,) = exits[monitor]['on_exit'](_Event(1), None)
    assert type(stop).__name__ == 'EmitEvent'
    assert lines[-1] == ('error', 'mission not reached: uav2/mission_monitor collided (with uav1)')
    assert launch._ENDING.status() == 1
    # A namespace for a fleet is refused (each vehicle's nodes need /<name>): one line, 2.
    other = load_launch_file(
        monkeypatch, {'scenario': str(fleet_file), 'bag': str(bag.with_name('m.mcap')),
                      'record': 'false', 'use_lockstep': 'true', 'rate': '0', 'namespace': 'x'},
        lines,
    )  # fmt: skip
    assert [type(a).__name__ for a in other._nodes(None)] == ['EmitEvent']
    assert lines[-1][0] == 'error' and 'namespace:=x' in lines[-1][1]
    assert other._ENDING.status() == 2


def test_the_launch_file_of_one_vehicle_ends_at_any_nodes_exit(monkeypatch, tmp_path):
    lines = []
    launch = load_launch_file(
        monkeypatch, {'bag': str(tmp_path / 'o.mcap'), 'record': 'false',
                      'use_lockstep': 'true', 'rate': '0', 'namespace': 'uav7'}, lines,
    )  # fmt: skip
    actions = launch._nodes(None)
    nodes = [a.kwargs for a in actions if type(a).__name__ == 'Node']
    assert [n['namespace'] for n in nodes] == ['uav7'] * 4
    exits = _handlers(actions, 'OnProcessExit')
    finish = exits[('uav7', 'quad_sim_node')]['on_exit'](_Event(-9), None)
    assert [type(a).__name__ for a in finish] == ['EmitEvent']
    assert lines[-1] == ('error', 'mission failed: quad_sim exited with SIGKILL')
    assert launch._ENDING.status() == 3
    # The stop that follows (the monitor exits 0 without a verdict) changes nothing.
    assert exits[('uav7', 'mission_monitor_node')]['on_exit'](_Event(0), None) is None
    assert launch._ENDING.status() == 3


def test_the_launch_file_says_130_at_ctrl_c_and_2_for_a_bad_rate(monkeypatch, tmp_path):
    lines = []
    launch = load_launch_file(
        monkeypatch, {'bag': str(tmp_path / 'c.mcap'), 'record': 'false',
                      'use_lockstep': 'true', 'rate': '0'}, lines,
    )  # fmt: skip
    actions = launch._nodes(None)
    (shutdown,) = _handlers(actions, 'OnShutdown').values()
    shutdown['on_shutdown'](_Event(due_to_sigint=False), None)  # its own shutdown: nothing
    assert launch._ENDING.status() == 0 and not lines
    shutdown['on_shutdown'](_Event(due_to_sigint=True), None)
    assert lines == [('error', 'mission interrupted by SIGINT (Ctrl-C): stopping every node')]
    assert launch._ENDING.status() == 130
    bad = load_launch_file(
        monkeypatch, {'bag': str(tmp_path / 'd.mcap'), 'record': 'false',
                      'use_lockstep': 'true', 'rate': '-1'}, lines,
    )  # fmt: skip
    assert [type(a).__name__ for a in bad._nodes(None)] == ['EmitEvent']  # no node
    assert lines[-1] == (
        'error',
        'mission.launch.py: rate:=-1: expected a finite number >= 0 (sim seconds per wall '
        'second; 0: as fast as the machine allows)',
    )
    assert bad._ENDING.status() == 2 and not bad._ENDING.armed


def test_the_launch_file_refuses_what_apf_mission_refuses(tmp_path, monkeypatch):
    arguments = {'bag': str(tmp_path / 'l.mcap'), 'record': 'false', 'use_lockstep': 'true'}
    refusals = {
        'real_time_factor = 1000000000.0 is out of range [0, 1000]': ({'rate': '1e9'}, '0'),
        "ROS_DOMAIN_ID='0x10'": ({'rate': '0'}, '0x10'),
    }
    for named, (more, domain) in refusals.items():
        monkeypatch.setenv('ROS_DOMAIN_ID', domain)
        lines = []
        launch = load_launch_file(monkeypatch, {**arguments, **more}, lines)
        assert [type(a).__name__ for a in launch._nodes(None)] == ['EmitEvent']  # no node
        ((level, line),) = lines
        assert level == 'error' and line.startswith('mission.launch.py: ') and named in line
        assert launch._ENDING.status() == 2


def test_the_report_names_the_fleet_s_figures_folder_by_folder(fleet_file):
    from dataclasses import replace

    plots = Path('bags/x_report/plots')
    figures = [plots / 'fleet.png'] + [
        plots / v / name for v in ('uav1', 'uav2') for name in ('field.png', 'altitude.png')
    ]
    text = format_report(replace(fleet_result(fleet_file), plots=figures))
    assert (
        f'  plots                  {plots}/ (fleet.png; in uav1/, uav2/: field.png, altitude.png)'
        in text
    )
    uneven = format_report(replace(fleet_result(fleet_file), plots=figures[:-1]))
    assert 'uav1/altitude.png, uav2/field.png)' in uneven


@pytest.mark.ros
def test_another_fleet_s_vehicle_node_on_the_graph_is_a_conflict():
    import rclpy
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node

    from apf_mission.mission import graph_conflict

    other = Context()
    rclpy.init(context=other)
    intruder = Node('quad_controller', namespace='/uav2', context=other)
    mine = Context()
    rclpy.init(context=mine)
    watcher = Node('apf_mission', namespace='/uav1', context=mine)
    executor = SingleThreadedExecutor(context=mine)
    executor.add_node(watcher)
    try:
        found = graph_conflict(
            watcher, executor, wait=0.5, longest=10.0, vehicles=['uav1', 'uav2']
        )
        assert found.startswith('uav2/quad_controller already running')
        # Without the fleet's names only the watcher's own namespace is looked in.
        assert graph_conflict(watcher, executor, wait=0.3, longest=0.3) == ''
    finally:
        executor.shutdown()
        watcher.destroy_node()
        intruder.destroy_node()
        mine.try_shutdown()
        other.try_shutdown()


def test_the_launch_file_gives_its_nodes_the_domain_as_rcl_reads_it(monkeypatch, tmp_path):
    monkeypatch.setenv('ROS_DOMAIN_ID', ' 7 ')  # rcl refuses the blanks; the lock takes 7
    launch = load_launch_file(
        monkeypatch, {'bag': str(tmp_path / 'e.mcap'), 'record': 'false',
                      'use_lockstep': 'true', 'rate': '0'},
    )  # fmt: skip
    settings = [
        a.args for a in launch._nodes(None) if type(a).__name__ == 'SetEnvironmentVariable'
    ]
    assert ('ROS_DOMAIN_ID', '7') in settings


def test_the_launch_file_flies_sixteen_vehicles_in_the_processes_apf_mission_starts(
    monkeypatch, tmp_path
):
    """test/scenarios/fleet_lanes16.yaml through mission.launch.py: the five processes of
    apf_mission's commands (each role's 16 nodes in one), and the launch ends by itself
    once the monitors' process has said every vehicle's verdict."""
    scenario = Path(__file__).parents[3] / 'test' / 'scenarios' / 'fleet_lanes16.yaml'
    bag = tmp_path / 'lanes.mcap'
    lines = []
    launch = load_launch_file(
        monkeypatch, {'scenario': str(scenario), 'bag': str(bag), 'record': 'true',
                      'use_lockstep': 'true', 'rate': '0.0'}, lines,
    )  # fmt: skip
    actions = launch._nodes(None)
    nodes = [a.kwargs for a in actions if type(a).__name__ == 'Node']
    setup = validate(MissionConfig(scenario_path=scenario, bag=tmp_path / 'v.mcap'))
    assert sorted(n['executable'] for n in nodes) == sorted(
        c.executable for c in setup.commands.values()
    )
    assert len(nodes) == 5
    names = [f'/uav{k}' for k in range(1, 17)]
    for n in nodes:
        if n['executable'] in ('apf_planner_node', 'quad_controller_node', 'mission_monitor_node'):
            assert [a for a in n['arguments'] if a.startswith('/uav')] == names
    exits, outputs = _handlers(actions, 'OnProcessExit'), _handlers(actions, 'OnProcessIO')
    monitor = (None, 'mission_monitor_node')
    for k in range(1, 16):
        text = f'[INFO] [uav{k}.mission_monitor]: mission reached: hovering\n'.encode()
        outputs[monitor]['on_stderr'](_Event(text=text))
    outputs[monitor]['on_stderr'](
        _Event(text=b'[INFO] [uav16.mission_monitor]: mission reached: hovering\n')
    )
    (stop,) = exits[monitor]['on_exit'](_Event(0), None)
    assert type(stop).__name__ == 'EmitEvent'
    assert lines[-1] == ('info', 'mission reached: all 16 vehicles reached')
    assert launch._ENDING.status() == 0


def test_the_launch_file_starts_a_sensed_mission_as_apf_mission_does(monkeypatch, tmp_path):
    """A scenario flown on the scans: the launch file's processes and parameters are
    apf_mission's (its start gate waiting for the planner, the controller and the recorder
    on the scans), but for apf_mission's own watcher and the monitor's exit."""
    path = Path(__file__).resolve().parents[3] / 'test' / 'scenarios' / 'sensed.yaml'
    bag = tmp_path / 's.mcap'
    launch = load_launch_file(
        monkeypatch, {'scenario': str(path), 'bag': str(bag), 'record': 'true',
                      'use_lockstep': 'true', 'rate': '0'},
    )  # fmt: skip
    nodes = {
        a.kwargs['executable']: a.kwargs for a in launch._nodes(None) if type(a).__name__ == 'Node'
    }
    mission = validate(MissionConfig(scenario_path=path, bag=bag.with_name('m.mcap')))
    commands = {c.executable: c for c in mission.commands.values()}
    assert set(nodes) == set(commands)
    for executable, command in commands.items():
        params = nodes[executable]['parameters'][0] if nodes[executable]['parameters'] else {}
        expected = dict(command.params)
        if executable == 'mission_monitor_node':
            expected['exit_on_verdict'] = True
        if executable == 'quad_sim_node':
            gate = expected.pop('start_gate').split()
            given = params.pop('start_gate').split()
            assert given == [e for e in gate if not e.startswith('apf_mission:')]
            assert {'apf_planner:scan', 'quad_controller:scan', 'apf_recorder:scan'} <= set(given)
            assert 'apf_recorder:planner/map' in given
        if executable == 'apf_record':
            assert nodes[executable]['arguments'][:1] == ['--output']
            continue
        assert params == expected, executable
