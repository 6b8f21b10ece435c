"""The mission's bag when things go wrong: the recorder killed mid-flight, the disk filling
up mid-flight, a bag folder that is full or read-only from the start; and the bag
commands handed special files instead of a bag (a FIFO, /dev/zero, a directory, ...).

The disks are small tmpfs mounts (``mount -t tmpfs``: the tests run as root, as on the
project's machine and CI), unmounted at the end of each test.
"""

from __future__ import annotations

import contextlib
import errno
import io
import json
import os
import signal
import subprocess
import time
from collections.abc import Iterator
from pathlib import Path

import pytest
from nav_msgs.msg import Odometry
from rclpy.serialization import deserialize_message
from ros_helpers import executable, scenario_path

from apf_bag.bag_reader import read_bag, recover_bag
from apf_common import topics
from apf_mission.mission import MissionConfig, format_report, run_mission
from apf_mission.mission_core import Limits, Outcome

pytestmark = pytest.mark.ros

KILL_AT = 3.0  # s of sim time: well into the small scenario's flight (about 9 s)
FREEZE = 0.6  # wall s the flight is held before the kill


@contextlib.contextmanager
def small_disk(path: Path, size: str, *options: str) -> Iterator[Path]:
    """A tmpfs of ``size`` mounted at ``path`` for the duration."""
    path.mkdir()
    mount = subprocess.run(
        ['mount', '-t', 'tmpfs', '-o', ','.join([f'size={size}', *options]), 'tmpfs', str(path)],
        capture_output=True,
        text=True,
    )
    assert mount.returncode == 0, f'these tests mount a tmpfs (root needed): {mount.stderr}'
    try:
        yield path
    finally:
        subprocess.run(['umount', '-l', str(path)], capture_output=True)


def fill(disk: Path) -> None:
    """Write a file until the disk is full."""
    with open(disk / 'filler', 'wb', buffering=0) as filler:
        block = bytes(64 * 1024)
        while True:
            try:
                filler.write(block)
            except OSError as err:
                assert err.errno == errno.ENOSPC
                break
        with contextlib.suppress(OSError):
            while True:
                filler.write(b'\0' * 512)


def last_odometry_stamp(bag) -> float:
    stamps = [
        deserialize_message(m.data, Odometry).header.stamp for m in bag.on('/' + topics.ODOM)
    ]
    return max(s.sec + s.nanosec * 1e-9 for s in stamps)


def test_a_killed_recorder_loses_at_most_a_quarter_second_of_sim_time(tmp_path):
    """SIGKILL mid-flight; the bag must end within 0.25 s of sim time of the kill.

    The sim time at the kill: the newest odometry this mission's runner had taken when it
    sent SIGKILL (its monitor keeps only the newest odometry). The flight is held for
    FREEZE wall seconds first (the simulator stopped with SIGSTOP, resumed after the
    kill), so that the recorder has taken every message sent to it: what is measured is
    what a kill loses of what the recorder had, the chunk it was filling. Without the
    hold, a recorder starved of CPU by a loaded machine has not received the newest
    messages yet, and those are lost too (docs/bags.md gives the figures). FREEZE is
    shorter than the recorder's wall-time flush (1 s), so only its sim-time flush can
    have put the last chunk on disk.
    """
    kill: dict[str, float] = {}

    def kill_recorder(monitor, processes) -> None:
        t = monitor.judge.sim_time
        if 'sim_time' in kill or t is None or t < KILL_AT:
            return
        if 'held' not in kill:
            processes['quad_sim'].signal(signal.SIGSTOP)
            kill['held'] = time.monotonic()
        elif time.monotonic() - kill['held'] >= FREEZE:
            kill['sim_time'] = t
            processes['apf_record'].signal(signal.SIGKILL)
            processes['quad_sim'].signal(signal.SIGCONT)

    bag_path = tmp_path / 'killed.mcap'
    result = run_mission(
        MissionConfig(
            scenario_path=scenario_path('small'),
            bag=bag_path,
            plots=False,
            quiet=True,
            on_tick=kill_recorder,
            limits=Limits(sim_time=60.0, wall_time=240.0),
        )
    )
    assert 'sim_time' in kill, 'the flight never reached the kill time'
    assert result.outcome is Outcome.NODE_FAILED and result.exit_code == 3
    assert 'apf_record' in result.reason and '-9' in result.reason
    assert result.recording_error == 'apf_record exited with status -9'
    killed = read_bag(bag_path)
    assert killed.truncated and not killed.damaged
    recovered = recover_bag(bag_path, tmp_path / 'recovered.mcap')
    fixed = read_bag(tmp_path / 'recovered.mcap')
    assert fixed.complete and len(fixed.messages) == len(recovered.messages)
    lost = kill['sim_time'] - last_odometry_stamp(fixed)
    assert lost <= 0.25, f'the bag ends {lost:.2f} s of sim time before the kill'
    assert result.analysis is not None and result.analysis['bag']['truncated'] is True


def test_a_disk_that_fills_mid_flight_fails_the_mission_with_the_recorders_reason(tmp_path):
    filled: dict[str, float] = {}
    with small_disk(tmp_path / 'disk', '2m') as disk:

        def fill_disk(monitor, processes) -> None:
            t = monitor.judge.sim_time
            if not filled and t is not None and t >= 1.0:
                filled['at'] = t
                fill(disk)

        out = io.StringIO()
        bag = disk / 'flight.mcap'
        result = run_mission(
            MissionConfig(
                scenario_path=scenario_path('small'),
                bag=bag,
                out=out,
                on_tick=fill_disk,
                report_fallback=tmp_path / 'elsewhere',
                limits=Limits(sim_time=60.0, wall_time=240.0),
            )
        )
        assert filled, 'the flight never reached 1 s'
        terminal = out.getvalue()
        assert result.exit_code == 3 and result.outcome is Outcome.NODE_FAILED
        # Whichever came first: the recorder's exit mid-flight, or the verdict (then the
        # failed recording overrides it).
        assert 'disk full' in result.reason
        assert result.reason.startswith(('apf_record exited', 'the recording failed'))
        assert 'disk full' in result.recording_error
        assert 'Traceback' not in terminal
        # The recorder's exit is noted on the terminal when it came first; either way the
        # report that apf_mission prints names it.
        assert 'disk full' in terminal or result.reason.startswith('the recording failed')
        assert 'disk full' in format_report(result).splitlines()[0]
        # The report did not fit beside the bag: it is in the fallback folder, whole.
        beside = disk / 'flight_report' / 'report.json'
        assert not beside.exists() or json.loads(beside.read_text())
        assert result.report_path is not None
        assert result.report_path.is_relative_to(tmp_path / 'elsewhere')
        report = json.loads(result.report_path.read_text())
        assert report['exit_code'] == 3 and 'disk full' in report['recording_error']
        assert f'report.json written to {result.report_path}' in terminal
        # The bag keeps what reached the disk, readable up to its cut; never 0 bytes.
        assert bag.stat().st_size > 0
        kept = read_bag(bag)
        assert kept.truncated and len(kept.on('/' + topics.ODOM)) > 0
        # The recorder stops at the full disk: the bag ends soon after the fill. 'at' is
        # the runner's view of sim time, which on a loaded machine lags the flight by up
        # to a couple of seconds of sim time (its monitor drains odometry between ticks).
        assert last_odometry_stamp(kept) <= filled['at'] + 3.0


def run_cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [executable('apf_mission'), str(scenario_path('small')), *args],
        capture_output=True,
        text=True,
        timeout=120,
    )


@pytest.mark.parametrize('state', ['full', 'read-only'])
def test_a_bag_folder_full_or_read_only_from_the_start_is_refused(tmp_path, state):
    options = ('ro',) if state == 'read-only' else ()
    with small_disk(tmp_path / 'disk', '256k', *options) as disk:
        if state == 'full':
            fill(disk)
        before = sorted(p.name for p in disk.iterdir())
        result = run_cli('--bag', str(disk / 'flight.mcap'))
        assert result.returncode == 2, result.stdout + result.stderr
        (line,) = result.stderr.strip().splitlines()
        why = 'disk full' if state == 'full' else 'not writable'
        assert line.startswith('apf_mission: ') and why in line and 'flight.mcap' in line
        assert sorted(p.name for p in disk.iterdir()) == before  # no bag, no report folder
        recorder = subprocess.run(
            [executable('apf_record'), '-o', str(disk / 'direct.mcap')],
            capture_output=True,
            text=True,
            timeout=60,
        )
        assert recorder.returncode == 2 and why in recorder.stderr
        assert 'Traceback' not in recorder.stderr
        assert sorted(p.name for p in disk.iterdir()) == before  # not even a 0-byte file


@pytest.fixture
def special_files(tmp_path) -> dict[str, Path]:
    """Paths that are not bag files: a FIFO nobody writes to, /dev/zero, a directory, a
    symlink to /dev/zero, a missing file, /etc/passwd, an empty file, and a file whose
    name holds a newline and a control character."""
    fifo = tmp_path / 'fifo.mcap'
    os.mkfifo(fifo)
    link = tmp_path / 'zero.mcap'
    link.symlink_to('/dev/zero')
    folder = tmp_path / 'folder.mcap'
    folder.mkdir()
    empty = tmp_path / 'empty.mcap'
    empty.touch()
    odd = tmp_path / 'two\nlines\x1b.mcap'
    odd.write_bytes(b'not a bag')
    return {
        'FIFO': fifo,
        '/dev/zero': Path('/dev/zero'),
        'directory': folder,
        'symlink to /dev/zero': link,
        'missing': tmp_path / 'missing.mcap',
        '/etc/passwd': Path('/etc/passwd'),
        'empty file': empty,
        'name with a newline': odd,
    }


EXPECTED_REFUSAL = {
    'FIFO': 'it is a FIFO, not a regular file',
    '/dev/zero': 'it is a character device, not a regular file',
    'directory': 'it is a directory, not a regular file',
    'symlink to /dev/zero': 'it is a character device, not a regular file',
    'missing': 'No such file or directory',
    '/etc/passwd': 'not an MCAP file',
    'empty file': 'not an MCAP file',
    'name with a newline': 'not an MCAP file',
}


@pytest.mark.parametrize(
    'command', [['apf_analyze'], ['apf_play'], ['apf_record', '--recover']], ids=str
)
def test_special_files_are_refused_by_type_in_one_line(special_files, tmp_path, command):
    """Each refused before it is read (a FIFO never blocks, /dev/zero is never read): one
    line naming what it is, exit status 2, no traceback, within the timeout."""
    for name, path in special_files.items():
        args = [executable(command[0]), *command[1:], str(path)]
        if command[0] == 'apf_record':
            args += ['--output', str(tmp_path / f'recovered_{len(name)}.mcap')]
        result = subprocess.run(args, capture_output=True, text=True, timeout=60)
        assert result.returncode == 2, (name, result.stderr)
        assert 'Traceback' not in result.stderr, (name, result.stderr)
        (line,) = result.stderr.strip().splitlines()
        assert line.startswith(f'{command[0]}: '), (name, line)
        assert EXPECTED_REFUSAL[name] in line, (name, line)
    assert not list(tmp_path.glob('recovered_*'))
