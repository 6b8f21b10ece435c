"""The mission runner when things go wrong: a node dies mid-flight; the user presses Ctrl-C.

Either way every node is stopped, the bag is finalized and kept, and the exit status says
what happened.
"""

import json
import signal
import subprocess
import time
from pathlib import Path

import pytest
from ros_helpers import executable, scenario_path, start, stop

from apf_mission.mission import (
    MCAP_MAGIC,
    MissionConfig,
    MissionConflictError,
    format_report,
    run_mission,
)
from apf_mission.mission_core import Limits, Outcome

pytestmark = pytest.mark.ros


def stopped_cleanly(name: str, code: int, logs: Path) -> bool:
    """Exit 0, or the one crash that Fast DDS 2.14 (the wheels' DDS) has after a peer was
    SIGKILLed: a segmentation fault as the node's participant closes its shared-memory
    port in ``destroy_node``, after the node's work is done (docs/mission.md, "A node
    killed with SIGKILL"). Any other status, or a crash anywhere else, is a failure."""
    if code == 0:
        return True
    log = (logs / f'{name}.log').read_text()
    teardown = log.rsplit('Fatal Python error: Segmentation fault', 1)[-1]
    return (
        code == -signal.SIGSEGV
        and 'Fatal Python error: Segmentation fault' in log
        and 'in destroy_node' in teardown
        and 'in run_node' in teardown
    )


def test_only_the_known_teardown_crash_counts_as_a_clean_stop(tmp_path):
    stack = (
        'Fatal Python error: Segmentation fault\n\nCurrent thread 0x7f (most recent call first):\n'
        '  File "rclpy/node.py", line 1965 in destroy_node\n'
        '  File "apf_common/node_main.py", line 111 in run_node\n'
    )
    (tmp_path / 'teardown.log').write_text('[INFO] plan of 90 waypoints\n' + stack)
    (tmp_path / 'flight.log').write_text(
        'Fatal Python error: Segmentation fault\n  File "controller_node.py", line 9 in _on_odom\n'
    )
    (tmp_path / 'silent.log').write_text('[INFO] plan of 90 waypoints\n')
    assert stopped_cleanly('silent', 0, tmp_path)
    assert stopped_cleanly('teardown', -signal.SIGSEGV, tmp_path)
    assert not stopped_cleanly('teardown', -signal.SIGKILL, tmp_path)
    assert not stopped_cleanly('teardown', 1, tmp_path)
    assert not stopped_cleanly('flight', -signal.SIGSEGV, tmp_path)
    assert not stopped_cleanly('silent', -signal.SIGSEGV, tmp_path)


def test_a_node_that_dies_mid_flight_ends_the_mission_and_the_bag_is_kept(tmp_path):
    killed: dict[str, float] = {}

    def kill_sim(monitor, processes) -> None:
        t = monitor.judge.sim_time
        if not killed and t is not None and t >= 1.0:
            processes['quad_sim'].signal(signal.SIGKILL)
            killed['at'] = t

    result = run_mission(
        MissionConfig(
            scenario_path=scenario_path('small'),
            bag=tmp_path / 'dead.mcap',
            plots=False,
            quiet=True,
            on_tick=kill_sim,
            # Paced: unpaced, the whole flight can pass within one stall of this process
            # on a loaded machine, and the goal is reached before the kill.
            real_time_factor=2.0,
            limits=Limits(sim_time=60.0, wall_time=240.0),
        )
    )
    assert killed, 'the simulator was never seen flying'
    assert result.outcome is Outcome.NODE_FAILED and result.exit_code == 3
    assert 'quad_sim' in result.reason and '-9' in result.reason
    codes = result.node_exit_codes
    assert codes['quad_sim'] == -9
    for name in ('quad_controller', 'apf_planner', 'mission_monitor'):
        assert stopped_cleanly(name, codes[name], result.report_dir / 'logs')
    assert codes['apf_record'] == 0
    assert result.bag_finalized and result.bag.read_bytes().endswith(MCAP_MAGIC)
    assert result.analysis is not None, result.analysis_error
    # The bag holds the flight up to the kill (odometry every 20 ms, flushed on close).
    assert result.analysis['flight_time_s'] >= killed['at'] - 0.1


def test_a_node_that_dies_before_sim_time_moves_fails_the_mission_with_its_report(tmp_path):
    """Killed at the release, the controller never answers t = 0: the simulator holds it
    (its start gate waits for the controller), the bag holds that (a flight that ends at
    t = 0) and the runner has no sim time: the report is written all the same."""
    killed = []

    def kill_controller(monitor, processes) -> None:
        if not killed:
            processes['quad_controller'].signal(signal.SIGKILL)
            killed.append(monitor.judge.sim_time)

    result = run_mission(
        MissionConfig(
            scenario_path=scenario_path('small'),
            bag=tmp_path / 'early.mcap',
            plots=False,
            quiet=True,
            on_tick=kill_controller,
        )
    )
    assert killed == [None], killed  # before sim time moved
    assert result.outcome is Outcome.NODE_FAILED and result.exit_code == 3
    assert 'quad_controller exited with status -9' in result.reason
    report = json.loads((tmp_path / 'early_report' / 'report.json').read_text())
    assert report['outcome'] == 'node failed' and report['exit_code'] == 3
    assert report['node_exit_codes']['quad_controller'] == -9
    assert report['sim_time_s'] in (None, 0.0) and 'report_error' not in report
    text = format_report(result)
    assert text.startswith('== mission small: NODE FAILED (quad_controller exited with status -9')
    assert result.bag_finalized


def test_ctrl_c_stops_every_node_and_keeps_the_bag(tmp_path):
    bag = tmp_path / 'interrupted.mcap'
    proc = subprocess.Popen(
        # Paced at real time, so the flight is surely still going when Ctrl-C lands.
        [
            executable('apf_mission'),
            str(scenario_path('small')),
            '--bag',
            str(bag),
            '--no-plots',
            '--realtime-factor',
            '1',
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    lines = []
    try:
        deadline = time.monotonic() + 120.0
        for line in proc.stdout:  # progress: one line a second when not on a terminal
            lines.append(line)
            if line.startswith('t ') and float(line.split()[1]) >= 1.0:
                break
            assert time.monotonic() < deadline, ''.join(lines)
        proc.send_signal(signal.SIGINT)
        output, _ = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    output = ''.join(lines) + output
    assert proc.returncode == 130, output
    assert 'INTERRUPTED' in output and 'SIGINT' in output
    assert 'Traceback' not in output
    assert bag.read_bytes().endswith(MCAP_MAGIC), 'the bag was not finalized'
    report = json.loads((tmp_path / 'interrupted_report' / 'report.json').read_text())
    assert report['outcome'] == 'interrupted' and report['bag_finalized'] is True
    assert set(report['node_exit_codes'].values()) == {0}, report['node_exit_codes']
    assert report['analysis']['flight_time_s'] >= 1.0


def test_a_mission_refuses_to_start_beside_another_missions_nodes(tmp_path):
    other = start('quad_sim_node')  # someone else's simulator in this domain
    try:
        probe_deadline = time.monotonic() + 60.0
        while 'up' not in (other.stdout.readline() or '') and time.monotonic() < probe_deadline:
            pass
        with pytest.raises(
            MissionConflictError, match=r'(quad_sim|quad/odom).* already running in ROS_DOMAIN_ID'
        ):
            run_mission(
                MissionConfig(
                    scenario_path=scenario_path('small'),
                    bag=tmp_path / 'no.mcap',
                    quiet=True,
                    graph_wait=10.0,  # discovery on a loaded machine can be slow
                )
            )
    finally:
        code, output = stop(other)
    assert code == 0, output
    assert not (tmp_path / 'no.mcap').exists()
    assert not (tmp_path / 'no_report').exists()


def test_two_missions_started_a_tenth_of_a_second_apart_never_both_fly(tmp_path):
    def mission(name: str) -> subprocess.Popen:
        return subprocess.Popen(
            [
                executable('apf_mission'),
                str(scenario_path('small')),
                '--bag',
                str(tmp_path / f'{name}.mcap'),
                '--no-plots',
            ],
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
        )

    first = mission('first')
    time.sleep(0.1)
    second = mission('second')
    outputs = {}
    for name, proc in (('first', first), ('second', second)):
        out, _ = proc.communicate(timeout=240)
        outputs[name] = (proc.returncode, out)
    codes = sorted(code for code, _ in outputs.values())
    assert codes == [0, 2], outputs  # one flew to its goal, the other was refused
    refused = next(out for code, out in outputs.values() if code == 2)
    assert 'another mission' in refused and 'ROS_DOMAIN_ID' in refused
    flown = [name for name, (code, _) in outputs.items() if code == 0]
    assert len(flown) == 1 and (tmp_path / f'{flown[0]}.mcap').exists()


def test_a_reader_that_goes_away_silences_the_output_and_nothing_else(tmp_path):
    """`apf_mission | head -2`: the pipe breaks at the third line; the mission flies on,
    every node is stopped, the bag is finalized, the report written, the status is the
    flight's."""
    bag = tmp_path / 'piped.mcap'
    proc = subprocess.Popen(
        [
            *(executable('apf_mission'), str(scenario_path('small'))),
            *('--bag', str(bag), '--no-plots', '--timeout', '60'),
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
    )
    first = proc.stdout.readline()
    proc.stdout.close()  # as head does once it has its lines
    _, errors = proc.communicate(timeout=240)
    assert first.startswith(b'apf_mission: scenario small')
    assert proc.returncode == 0, errors.decode()
    assert b'Traceback' not in errors and b'Broken pipe' not in errors, errors.decode()
    report = json.loads((tmp_path / 'piped_report' / 'report.json').read_text())
    assert report['outcome'] == 'reached' and report['bag_finalized'] is True
    assert set(report['node_exit_codes'].values()) == {0}, report['node_exit_codes']
