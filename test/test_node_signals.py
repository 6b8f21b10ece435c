"""No node outlives SIGINT and SIGTERM: signals at every moment of a node's life, and a
stop that is stuck in C (apf_common.node_main: the first signal stops the node in order,
a SIGTERM after it ends it at once; a stop longer than STOP_LIMIT_S ends with status 1).

A launcher (``ros2 launch``, ``apf_mission``) sends SIGINT, then SIGTERM a few seconds
later, then SIGKILL: a node must be gone by the SIGTERM at the latest, whatever its main
thread is doing.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time

import pytest
from ros_helpers import executable

from apf_common.node_main import (
    HOLD_VARIABLE,
    LAUNCHER_VARIABLE,
    READY_LINE,
    START_LINE,
    STOP_LIMIT_S,
)

pytestmark = pytest.mark.ros

# A node whose teardown deadlocks in C with the GIL held (a mutex locked twice from C):
# no Python code, so no Python signal handler, runs in this process again.
STUCK_NODE = """
import ctypes
from rclpy.node import Node
from apf_common.node_main import run_node

class StuckStop(Node):
    def __init__(self):
        super().__init__('stuck_stop')
        self.create_timer(0.05, self.tick)
        self.ticked = False

    def tick(self):
        if not self.ticked:
            self.ticked = True
            print('spinning', flush=True)

    def destroy_node(self):
        print('stopping', flush=True)
        libc = ctypes.PyDLL(None)
        mutex = ctypes.create_string_buffer(128)  # zeroes: a default (normal) mutex
        libc.pthread_mutex_lock(mutex)
        libc.pthread_mutex_lock(mutex)  # never returns
        super().destroy_node()

raise SystemExit(run_node(StuckStop, 'stuck_stop', 'a stop that never ends', (),
                          node_name='stuck_stop'))
"""


class Output:
    """A process's merged output, read by a thread; wait for a line that holds a text."""

    def __init__(self, proc: subprocess.Popen) -> None:
        self.proc = proc
        self.lines: list[str] = []
        self._thread = threading.Thread(target=self._read, daemon=True)
        self._thread.start()

    def _read(self) -> None:
        for line in self.proc.stdout:
            self.lines.append(line)

    def wait_for(self, text: str, timeout: float = 60.0) -> bool:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if any(text in line for line in self.lines):
                return True
            if self.proc.poll() is not None:
                self._thread.join(5.0)
                return any(text in line for line in self.lines)
            time.sleep(0.02)
        return False

    def text(self) -> str:
        self._thread.join(5.0)
        return ''.join(self.lines)


def launch(argv: list[str], hold: bool = False) -> tuple[subprocess.Popen, Output]:
    env = dict(os.environ)
    env.pop(HOLD_VARIABLE, None)
    if hold:
        env[HOLD_VARIABLE] = '1'
    proc = subprocess.Popen(
        argv,
        stdin=subprocess.PIPE if hold else subprocess.DEVNULL,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        env=env,
    )
    return proc, Output(proc)


def ended(proc: subprocess.Popen, timeout: float) -> int | None:
    try:
        return proc.wait(timeout=timeout)
    except subprocess.TimeoutExpired:
        return None


def kill(proc: subprocess.Popen) -> None:
    if proc.poll() is None:
        proc.kill()
        proc.wait()


@pytest.mark.parametrize('again', [False, True], ids=['SIGTERM', 'SIGINT then SIGTERM'])
def test_a_stop_stuck_in_c_ends_at_sigterm_with_every_threads_stack(tmp_path, again):
    script = tmp_path / 'stuck_stop.py'
    script.write_text(STUCK_NODE)
    proc, out = launch([sys.executable, str(script)])
    try:
        assert out.wait_for('spinning'), out.text()
        proc.send_signal(signal.SIGINT)
        assert out.wait_for('stopping', 30.0), out.text()
        time.sleep(0.5)  # inside the deadlock
        assert proc.poll() is None  # a stop that never ends (the first signal is taken)
        if again:  # a non-interactive ros2 launch repeats the terminal's SIGINT: no force
            proc.send_signal(signal.SIGINT)
            assert ended(proc, 1.0) is None
        proc.send_signal(signal.SIGTERM)  # a launcher's escalation
        code = ended(proc, 10.0)
    finally:
        kill(proc)
    text = out.text()
    assert code == -signal.SIGTERM, text  # ended by SIGTERM, not by SIGKILL
    assert 'in destroy_node' in text and 'stuck_stop.py' in text, text  # where it was stuck


def test_a_stuck_stop_without_a_second_signal_ends_within_the_stop_limit(tmp_path):
    script = tmp_path / 'stuck_stop.py'
    script.write_text(STUCK_NODE)
    proc, out = launch([sys.executable, str(script)])
    try:
        assert out.wait_for('spinning'), out.text()
        proc.send_signal(signal.SIGTERM)
        assert out.wait_for('stopping', 30.0), out.text()
        code = ended(proc, STOP_LIMIT_S + 30.0)
    finally:
        kill(proc)
    text = out.text()
    assert code == 1, text
    assert 'Timeout (' in text and 'in destroy_node' in text, text


# -- the real nodes, a signal at each moment of their life -----------------------------------
# quad_sim_node in lockstep holds t_0 at its start gate, waiting for the other nodes and
# for the controller's commands; quad_controller_node waits for odometry and a plan.
NODES = [
    ('quad_sim_node', 'quad_sim up'),
    ('quad_controller_node', 'quad_controller up'),
]
MOMENTS = ['import', 'held', 'init', 'spin', 'twice', 'stop']


def signal_at(exe: str, up: str, moment: str, sig: int, ns: str) -> tuple[int | None, str]:
    """Start ``exe``, send ``sig`` at ``moment`` and give it a launcher's escalation: the
    exit status it ended with (None: it outlived SIGTERM too), and its output."""
    argv = [executable(exe), '--ros-args', '-r', f'__ns:={ns}']
    proc, out = launch(argv, hold=moment in ('held', 'init'))
    try:
        if moment == 'import':
            time.sleep(0.05)  # the interpreter is starting, the imports under way
        elif moment in ('held', 'init'):
            assert out.wait_for(READY_LINE), out.text()
            if moment == 'init':
                proc.stdin.write(f'{START_LINE}\n')
                proc.stdin.flush()  # it joins the graph: rclpy.init, the node, the spin
        else:
            assert out.wait_for(up), out.text()
        proc.send_signal(sig)
        if moment == 'twice':  # the terminal's Ctrl-C, then a non-interactive launch's
            time.sleep(0.02)
            proc.send_signal(signal.SIGINT)
        if moment == 'stop':
            time.sleep(0.02)
            proc.send_signal(signal.SIGTERM)  # while it stops: the escalation, early
        code = ended(proc, 15.0)
        if code is None:
            proc.send_signal(signal.SIGTERM)
            code = ended(proc, 5.0)
    finally:
        kill(proc)
    return code, out.text()


@pytest.mark.parametrize(('exe', 'up'), NODES, ids=[n[0] for n in NODES])
@pytest.mark.parametrize('moment', MOMENTS)
def test_a_signal_at_any_moment_of_a_nodes_life_ends_it(exe, up, moment):
    sig = signal.SIGTERM if moment == 'held' else signal.SIGINT
    code, text = signal_at(exe, up, moment, sig, f'/signals_{exe}_{moment}')
    assert code is not None, f'{exe} outlived SIGINT and SIGTERM:\n{text}'
    if moment == 'import':
        pass  # before its handlers: Python's default ends it (a KeyboardInterrupt)
    elif moment == 'stop':
        assert code in (0, -signal.SIGTERM), text  # stopped already, or ended at once
    else:  # a clean stop, however many SIGINTs
        assert code == 0 and 'Traceback' not in text and 'Current thread' not in text, text


# -- a launcher that dies (ros2 launch dies of a SIGTERM at once; any launcher of SIGKILL) --
LAUNCHER = f"""
import os, subprocess, sys
env = dict(os.environ, {LAUNCHER_VARIABLE}=str(os.getpid()))
node = subprocess.Popen(sys.argv[1:], env=env)
print('node', node.pid, flush=True)
node.wait()
"""


def gone(pid: int, timeout: float) -> bool:
    """True once process ``pid`` (not our child: no status to wait for) has exited."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        try:
            with open(f'/proc/{pid}/stat') as stat:
                if stat.read().rsplit(')', 1)[1].split()[0] == 'Z':
                    return True  # exited, not yet reaped by its new parent
        except FileNotFoundError:
            return True
        time.sleep(0.05)
    return False


@pytest.mark.parametrize('sig', [signal.SIGKILL, signal.SIGTERM], ids=['SIGKILL', 'SIGTERM'])
def test_a_node_stops_when_its_launcher_dies(sig):
    exe = 'quad_controller_node'
    argv = [executable(exe), '--ros-args', '-r', f'__ns:=/orphan_{sig.name.lower()}']
    proc, out = launch([sys.executable, '-c', LAUNCHER, *argv])
    pid = None
    try:
        assert out.wait_for('quad_controller up'), out.text()
        pid = int(next(line for line in out.lines if line.startswith('node ')).split()[1])
        proc.send_signal(sig)  # the launcher dies; nobody stops its node
        assert proc.wait(timeout=10.0) == -sig
        assert gone(pid, 15.0), f'{exe} outlived its launcher:\n{out.text()}'
    finally:
        kill(proc)
        if pid is not None and not gone(pid, 0.0):
            os.kill(pid, signal.SIGKILL)
    assert 'Traceback' not in out.text()


def test_a_node_whose_launcher_is_gone_already_never_flies():
    dead = subprocess.Popen([sys.executable, '-c', 'pass'])
    assert dead.wait() == 0
    env = dict(os.environ, **{LAUNCHER_VARIABLE: str(dead.pid)})
    proc = subprocess.Popen(
        [executable('quad_controller_node'), '--ros-args', '-r', '__ns:=/orphan_at_start'],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        env=env,
    )
    try:
        output, _ = proc.communicate(timeout=60.0)
    finally:
        kill(proc)
    assert proc.returncode == 0, output
    assert 'quad_controller up' not in output and 'Traceback' not in output


@pytest.mark.parametrize(
    'value', ['', 'abc', '0', '-1', '1', '1e3', ' 7 x', '99999999999999999999', str(2**22 + 1)]
)
def test_a_launcher_pid_that_is_no_pid_is_ignored(value):
    code = (
        'import time\n'
        'from apf_common.node_main import StopFlag, stop_with_launcher\n'
        'with StopFlag() as stop:\n'
        '    stop_with_launcher()\n'
        '    time.sleep(0.2)\n'
        "    print('stopped' if stop else 'running')\n"
    )
    env = dict(os.environ, **{LAUNCHER_VARIABLE: value})
    result = subprocess.run(
        [sys.executable, '-c', code], capture_output=True, text=True, env=env, timeout=60
    )
    assert result.returncode == 0 and result.stdout.strip() == 'running', result.stderr
