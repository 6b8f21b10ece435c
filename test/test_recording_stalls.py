"""A recorder that stalls (a loaded machine, a process descheduled) still records the whole
flight: the writers' histories cover the stall (``apf_common.qos.STREAM``), a stopping
node waits for its readers' acknowledgments (``node_main.wait_for_readers``), and what
DDS still loses is counted and said under the verdict.

The recorder is frozen with SIGSTOP for 0.3 s out of every 0.4 s, from the moment it
starts until it exits: the flight goes on at full speed meanwhile (lockstep waits for the
controller, not for the recorder), and at 10-15x real time each stall is 3-5 s of sim
time, far more than a shallow history would hold.
"""

import contextlib
import json
import os
import signal
import subprocess
import threading
import time
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from ros_helpers import executable, scenario_path

from apf_bag.recorder import LOST_MARKER

pytestmark = pytest.mark.ros

STALL_S, RUN_S = 0.3, 0.1


def recorder_pid(bag: Path) -> int | None:
    """The pid of the apf_record process writing ``bag``, None while there is none."""
    for entry in Path('/proc').iterdir():
        if not entry.name.isdigit():
            continue
        try:
            args = (entry / 'cmdline').read_bytes().split(b'\0')
        except OSError:
            continue
        if any(a.endswith(b'apf_record') for a in args) and str(bag).encode() in args:
            return int(entry.name)
    return None


def stall(bag: Path, done: threading.Event, stalls: list[int]) -> None:
    """SIGSTOP/SIGCONT the recorder of ``bag`` until it exits or ``done`` is set."""
    pid = None
    while not done.is_set() and pid is None:
        pid = recorder_pid(bag)
        time.sleep(0.01)
    while pid is not None and not done.is_set():
        try:
            os.kill(pid, signal.SIGSTOP)
            time.sleep(STALL_S)
            os.kill(pid, signal.SIGCONT)
            stalls.append(pid)
            time.sleep(RUN_S)
        except ProcessLookupError:
            return
    if pid is not None:
        with contextlib.suppress(ProcessLookupError):
            os.kill(pid, signal.SIGCONT)


def odometry_stamps(bag: Path) -> list[int]:
    with open(bag, 'rb') as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        return sorted(
            {
                m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec
                for _, _, _, m in reader.iter_decoded_messages(topics=['/quad/odom'])
            }
        )


def test_a_stalling_recorder_still_records_every_odometry_of_the_flight(tmp_path):
    bag = tmp_path / 'stalled.mcap'
    done, stalls = threading.Event(), []
    staller = threading.Thread(target=stall, args=(bag, done, stalls), daemon=True)
    staller.start()
    try:
        run = subprocess.run(
            [
                executable('apf_mission'),
                *(str(scenario_path('small')), '--bag', str(bag)),
                *('--timeout', '60', '--no-plots'),
            ],
            capture_output=True,
            text=True,
            timeout=240,
        )
    finally:
        done.set()
        staller.join(timeout=5.0)
    output = run.stdout + run.stderr
    assert run.returncode == 0, output
    assert len(stalls) >= 5, f'the recorder was stalled only {len(stalls)} times'
    report = json.loads((tmp_path / 'stalled_report' / 'report.json').read_text())
    assert report['outcome'] == 'reached'
    assert report['messages_lost'] is None and LOST_MARKER not in output, output
    assert report['warnings'] == [], report['warnings']

    stamps = np.array(odometry_stamps(bag))
    assert stamps[0] == 0
    period = np.median(np.diff(stamps))
    # Every odometry period, from t = 0 to the verdict and past it: nothing lost.
    assert np.all(np.diff(stamps) == period), np.flatnonzero(np.diff(stamps) != period)
    assert stamps[-1] * 1e-9 >= report['sim_time_s'] - 1e-9
    assert report['analysis']['odometry_gaps'] == []
