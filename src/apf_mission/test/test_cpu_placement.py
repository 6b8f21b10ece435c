"""apf_mission.cpu_placement: the lockstep pair on one CPU, the rest on the others."""

import os
import subprocess
import sys

import pytest

from apf_mission.cpu_placement import describe, place, placement, usable_cpus

KEYS = ['planner', 'sim', 'controller', 'monitor', 'recorder']


def test_the_pair_shares_the_first_cpu_and_the_rest_gets_the_others():
    plan = placement(KEYS, {0, 1}, lockstep=True, fleet=False)
    assert plan == {
        'planner': {1}, 'sim': {0}, 'controller': {0}, 'monitor': {1}, 'recorder': {1},
    }  # fmt: skip
    plan = placement(KEYS, [7, 3, 5, 4], lockstep=True, fleet=False)
    assert plan['sim'] == plan['controller'] == {3}
    assert plan['recorder'] == plan['planner'] == {4, 5, 7}


@pytest.mark.parametrize(
    ('keys', 'cpus', 'lockstep', 'fleet'),
    [
        (KEYS, {0}, True, False),  # one CPU: nothing to separate
        (KEYS, {0, 1}, False, False),  # no lockstep: no loop
        (KEYS, {0, 1}, True, True),  # a fleet: N controllers on one loop
        (['planner', 'sim', 'monitor'], {0, 1}, True, False),  # no controller
    ],
)
def test_nothing_is_placed_without_one_lockstep_pair_and_two_cpus(keys, cpus, lockstep, fleet):
    assert placement(keys, cpus, lockstep, fleet) is None


def test_placing_a_process_sets_every_thread_of_it():
    cpus = usable_cpus()
    # A process with a second thread already running: both threads must move.
    code = (
        'import threading, time, sys\n'
        'threading.Thread(target=time.sleep, args=(30,), daemon=True).start()\n'
        'print("up", flush=True); sys.stdin.readline()\n'
    )
    proc = subprocess.Popen(
        [sys.executable, '-c', code], stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True
    )
    try:
        assert proc.stdout.readline().strip() == 'up'
        target = {min(cpus)}
        assert place(proc.pid, target)
        tasks = [int(t) for t in os.listdir(f'/proc/{proc.pid}/task')]
        assert len(tasks) >= 2
        assert all(os.sched_getaffinity(t) == target for t in tasks)
    finally:
        proc.stdin.close()
        proc.wait(timeout=10)
    assert not place(proc.pid, {min(cpus)})  # gone: refused, not raised


def test_the_start_note_names_where_each_process_runs():
    plan = placement(KEYS, {0, 1, 2, 3}, lockstep=True, fleet=False)
    names = {'sim': 'quad_sim', 'controller': 'quad_controller'}
    line = describe(plan, names)
    assert line.startswith('CPU placement: ')
    assert 'quad_sim, quad_controller on CPU 0' in line
    assert 'planner, monitor, recorder on CPUs 1-3' in line
