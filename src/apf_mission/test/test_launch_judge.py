"""What ends mission.launch.py, without launch: every node's exit, a Ctrl-C, the monitors'
verdict lines, hostile node output and launch arguments (apf_mission.launch_judge)."""

import math

import pytest

from apf_common.contracts.mission_status import FAILED, TERMINAL, parse_verdict_line, verdict_line
from apf_mission.launch_judge import (
    BUFFER_LIMIT,
    LINE_LIMIT,
    LaunchJudge,
    NodeOutput,
    exit_text,
    read_arguments,
)

ONE = {
    'quad_sim': 'quad_sim_node',
    'apf_planner': 'apf_planner_node',
    'quad_controller': 'quad_controller_node',
    'mission_monitor': 'mission_monitor_node',
    'apf_record': 'apf_record',
}
FLEET = {'quad_sim': 'quad_sim_node'}
for _v in ('uav1', 'uav2', 'uav3', 'uav4'):
    FLEET |= {
        f'{_v}/apf_planner': 'apf_planner_node',
        f'{_v}/quad_controller': 'quad_controller_node',
        f'{_v}/mission_monitor': 'mission_monitor_node',
    }
FLEET_MONITORS = [n for n in FLEET if n.endswith('mission_monitor')]


def log(phase, reason, logger='mission_monitor'):
    """A verdict as rcutils prints it on the monitor's stderr."""
    return f'[INFO] [1766380000.123456789] [{logger}]: {verdict_line(phase, reason)}\n'


def one():
    return LaunchJudge(ONE, ['mission_monitor'])


def test_the_monitors_verdict_reached_ends_the_launch_with_0():
    judge = one()
    judge.on_output('mission_monitor', log('reached', 'hovering at the goal (0.012 m off)'))
    end = judge.on_exit('mission_monitor', 0)
    assert end.status == 0 and end.line == 'mission reached: hovering at the goal (0.012 m off)'
    assert judge.exit_status() == 0
    assert judge.exit_status(1) == 1  # launch's own error is not hidden by a reached flight
    # The others stopping afterwards (SIGINT, a teardown crash) change nothing.
    assert judge.on_exit('quad_sim', -11) is None and judge.on_exit('apf_record', 1) is None
    assert judge.end.status == 0


@pytest.mark.parametrize('phase', ['collided', 'timed_out'])
def test_a_collision_or_a_timeout_ends_it_with_1(phase):
    judge = one()
    judge.on_output('mission_monitor', log(phase, 'collision with wall_north'))
    end = judge.on_exit('mission_monitor', 1)
    assert end.status == 1 and end.line == f'mission {phase}: collision with wall_north'
    assert judge.exit_status() == 1


@pytest.mark.parametrize(
    ('name', 'code', 'shown'),
    [
        ('quad_sim', -9, 'SIGKILL'),
        ('apf_planner', -9, 'SIGKILL'),
        ('quad_controller', -11, 'SIGSEGV'),
        ('apf_planner', 0, 'status 0'),  # a clean exit mid-flight is a lost node too
        ('apf_planner', 1, 'status 1'),
        ('apf_record', 1, 'status 1'),
        ('quad_sim', -15, 'SIGTERM'),
    ],
)
def test_any_node_that_exits_before_the_verdict_ends_it_with_3_naming_it(name, code, shown):
    judge = one()
    end = judge.on_exit(name, code)
    assert end.status == 3
    assert end.line == f'mission failed: {name} exited with {shown}'
    assert judge.exit_status() == 3 and judge.exit_status(0) == 3
    # The monitor's 'reached' after that (it never gets one: the launch stops it) is too late.
    judge.on_output('mission_monitor', log('reached', 'hovering'))
    assert judge.on_exit('mission_monitor', 0) is None and judge.end.status == 3


def test_the_nodes_own_last_error_line_says_why():
    judge = one()
    judge.on_output('apf_record', b'[INFO] [apf_record]: recording\n')
    judge.on_output('apf_record', b'apf_record: bags/b.mcap: disk full (no space left')
    judge.on_output('apf_record', b' on device)\n')
    end = judge.on_exit('apf_record', 1)
    assert end.line == (
        'mission failed: apf_record exited with status 1: bags/b.mcap: disk full '
        '(no space left on device)'
    )


def test_a_node_that_refuses_its_parameters_at_start_up_ends_it_with_2():
    judge = one()
    refusal = 'parameter real_time_factor: -1.0 is below the minimum 0.0'
    judge.on_output('quad_sim', f'quad_sim_node: {refusal}')  # no newline: its last words
    end = judge.on_exit('quad_sim', 2)
    assert end.status == 2
    assert end.line == f'mission failed: quad_sim exited with status 2: {refusal}'


def test_a_monitor_that_exits_without_its_verdict_is_a_failure_never_reached():
    # Ctrl-C sent to the monitor alone: it stops cleanly (0), but it reported nothing.
    judge = one()
    judge.on_output('mission_monitor', '[INFO] [mission_monitor]: mission monitor up\n')
    end = judge.on_exit('mission_monitor', 0)
    assert end.status == 3
    assert end.line == 'mission failed: mission_monitor exited with status 0 before its verdict'


def test_a_failed_verdict_of_the_monitor_is_3():
    judge = one()
    reason = 'sim time stalled at 4.20 s for 60 s (the simulator stopped, or waits)'
    judge.on_output('mission_monitor', log(FAILED, reason))
    end = judge.on_exit('mission_monitor', 3)
    assert end.status == 3 and end.line == f'mission failed: mission_monitor: {reason}'


def test_ctrl_c_is_130_and_never_reached():
    judge = one()
    end = judge.on_interrupt('SIGINT (Ctrl-C)')
    assert end.status == 130 and 'interrupted by SIGINT (Ctrl-C)' in end.line
    assert 'reached' not in end.line
    # Every node then stops with 0, the monitor too, with no verdict: still 130.
    for name in ONE:
        assert judge.on_exit(name, 0) is None
    assert judge.exit_status() == 130 and judge.exit_status(0) == 130


def test_ctrl_c_after_the_end_changes_nothing():
    judge = one()
    judge.on_exit('quad_sim', -9)
    assert judge.on_interrupt() is None and judge.exit_status() == 3


def test_a_fleet_ends_at_the_last_verdict_reached_only_when_all_reached():
    judge = LaunchJudge(FLEET, FLEET_MONITORS)
    for k, name in enumerate(FLEET_MONITORS):
        judge.on_output(name, log('reached', f'hovering {k}', logger=name.replace('/', '.')))
        end = judge.on_exit(name, 0)
        assert (end is None) == (k < 3)
    assert end.status == 0 and end.line == 'mission reached: all 4 vehicles reached'


def test_a_fleet_with_one_vehicle_not_reached_is_1_and_names_it():
    judge = LaunchJudge(FLEET, FLEET_MONITORS)
    for name in FLEET_MONITORS:
        phase = 'collided' if name.startswith('uav3') else 'reached'
        judge.on_output(name, log(phase, 'collision with uav2'))
        end = judge.on_exit(name, 1 if phase == 'collided' else 0)
    assert end.status == 1
    assert end.line == 'mission not reached: uav3/mission_monitor collided (collision with uav2)'


def test_a_fleets_controller_lost_ends_it_at_once():
    judge = LaunchJudge(FLEET, FLEET_MONITORS)
    judge.on_output('uav1/mission_monitor', log('reached', 'hovering'))
    assert judge.on_exit('uav1/mission_monitor', 0) is None
    end = judge.on_exit('uav3/quad_controller', -9)
    assert (
        end.status == 3 and end.line == 'mission failed: uav3/quad_controller exited with SIGKILL'
    )


def test_a_verdict_line_from_a_node_that_is_not_a_monitor_is_no_verdict():
    judge = one()
    judge.on_output('apf_planner', log('reached', 'a planner that says so'))
    assert judge.on_exit('apf_planner', 0).status == 3


def test_the_monitors_list_must_be_nodes():
    with pytest.raises(ValueError, match='monitors not among the nodes: uav9/mission_monitor'):
        LaunchJudge(ONE, ['uav9/mission_monitor'])


# -- hostile output ------------------------------------------------------------------------
def test_a_verdict_line_split_over_chunks_and_bytes_is_read_whole():
    out = NodeOutput('mission_monitor_node')
    text = log('reached', 'hovering at the goal').encode()
    for k in range(0, len(text), 7):
        out.feed(text[k : k + 7])
    assert out.verdict == ('reached', 'hovering at the goal')


def test_an_endless_line_is_bounded_and_control_characters_never_reach_the_end_line():
    judge = one()
    judge.on_output('quad_sim', b'x' * (10 * BUFFER_LIMIT))  # no newline, ever
    assert len(judge.output['quad_sim']._rest) <= BUFFER_LIMIT
    judge.on_output('quad_sim', b'\nquad_sim_node: bad\x00\x1b[31m\x07 ' + b'y' * 5000)
    judge.on_output('quad_sim', b'\xff\xfe\n')  # not UTF-8
    end = judge.on_exit('quad_sim', 1)
    assert end.line.startswith('mission failed: quad_sim exited with status 1: bad')
    assert all(c.isprintable() for c in end.line) and '\n' not in end.line
    assert len(end.line) < LINE_LIMIT + 60


def test_a_verdict_in_the_unfinished_last_line_counts_at_the_exit():
    judge = one()
    judge.on_output('mission_monitor', log('reached', 'hovering').rstrip('\n'))
    assert judge.on_exit('mission_monitor', 0).status == 0


@pytest.mark.parametrize(
    'line',
    [
        'mission reached:',  # no reason, no space
        'mission reachedX: y',
        'mission waiting: sim time',  # not a verdict
        'mission flying: sim time is running',
        'the mission reached its goal',
        'submission reached: x',
        '',
    ],
)
def test_lines_that_are_not_verdicts(line):
    assert parse_verdict_line(line) is None


def test_every_verdict_line_reads_back():
    for phase in TERMINAL:
        line = verdict_line(phase, 'why\nit\tended ')
        assert '\n' not in line
        assert parse_verdict_line(f'[WARN] [1.0] [uav1.mission_monitor]: {line}') == (
            phase,
            'why it ended',
        )
    with pytest.raises(ValueError, match="'flying' is not a verdict"):
        verdict_line('flying', 'no')


def test_exit_texts():
    assert exit_text(-9) == 'SIGKILL' and exit_text(3) == 'status 3'
    assert exit_text(-200) == 'signal 200' and exit_text(None) == 'an unknown status'


# -- launch arguments ----------------------------------------------------------------------
def args(**over):
    return {'record': 'true', 'use_lockstep': 'true', 'rate': '0.0', **over}


def test_good_arguments():
    got = read_arguments(args(record=' False ', rate='2.5'))
    assert got.record is False and got.lockstep is True and got.rate == 2.5
    assert read_arguments(args(rate='-0.0')).rate == 0.0


@pytest.mark.parametrize(
    ('key', 'value', 'message'),
    [
        ('rate', '-1', 'rate:=-1: expected a finite number >= 0'),
        ('rate', '-1e-300', 'rate:=-1e-300: expected a finite number >= 0'),
        ('rate', 'nan', 'rate:=nan: expected a finite number >= 0'),
        ('rate', 'inf', 'rate:=inf: expected a finite number >= 0'),
        ('rate', '1e309', 'rate:=1e309: expected a finite number >= 0'),
        ('rate', '-1.7976931348623157e308', 'expected a finite number >= 0'),
        ('rate', 'fast', 'rate:=fast: expected a number'),
        ('rate', '', 'rate:=: expected a number'),
        ('rate', '1\x00', r'rate:=1\x00: expected a number'),
        ('rate', '../../etc/passwd', 'rate:=../../etc/passwd: expected a number'),
        ('rate', 'x' * 5000, 'rate:=' + 'x' * 57 + '...: expected a number'),
        ('record', 'yes', 'record:=yes: expected true or false'),
        ('use_lockstep', '\x1b[2J', r'use_lockstep:=\x1b[2J: expected true or false'),
        ('use_lockstep', '', 'use_lockstep:=: expected true or false'),
    ],
)
def test_bad_arguments_are_one_line_naming_the_argument(key, value, message):
    with pytest.raises(ValueError) as err:
        read_arguments(args(**{key: value}))
    text = str(err.value)
    assert message in text and '\n' not in text and len(text) < 200
    assert all(c.isprintable() for c in text)


def test_the_largest_finite_rate_is_taken():
    assert read_arguments(args(rate='1.7976931348623157e308')).rate == pytest.approx(
        1.7976931348623157e308
    )
    assert math.isfinite(read_arguments(args(rate='5e-324')).rate)


def test_one_process_hosting_every_vehicles_monitor_gives_each_verdict():
    """A fleet's monitors in one process (``--node /uavN``): a verdict per vehicle, told
    apart by the namespaced logger of each line; the end waits for all of them."""
    nodes = {'quad_sim': 'quad_sim_node', 'mission_monitor': 'mission_monitor_node'}
    judge = LaunchJudge(nodes, ['mission_monitor'], vehicles=3)
    for v in ('uav1', 'uav2'):
        judge.on_output('mission_monitor', log('reached', 'hovering', f'{v}.mission_monitor'))
    assert judge.on_exit('mission_monitor', 0) is None  # uav3's verdict never came
    judge = LaunchJudge(nodes, ['mission_monitor'], vehicles=3)
    for v in ('uav1', 'uav2', 'uav3'):
        phase = 'collided' if v == 'uav2' else 'reached'
        judge.on_output(
            'mission_monitor', log(phase, 'collision with uav3', f'{v}.mission_monitor')
        )
    end = judge.on_exit('mission_monitor', 1)
    assert end.status == 1
    assert end.line == 'mission not reached: uav2/mission_monitor collided (collision with uav3)'
