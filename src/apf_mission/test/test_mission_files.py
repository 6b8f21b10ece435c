"""The runner's files when the disk does not cooperate: the bag's folder checked before
anything starts, report.json never partial and written elsewhere when it must be, a node's
last lines kept when its log cannot be written."""

from __future__ import annotations

import errno
import json
import os
import sys
import tempfile
import time

import pytest

from apf_bag.bag_writer import BagError
from apf_mission import mission_launch
from apf_mission.mission import (
    REPORT_FALLBACK,
    check_bag_folder,
    fallback_report_dir,
    write_report,
)
from apf_mission.mission_launch import NodeCommand, NodeProcess, stop_processes


def test_the_bag_folder_is_made_and_checked_and_nothing_is_left(tmp_path):
    bag = tmp_path / 'new' / 'deeper' / 'b.mcap'
    check_bag_folder(bag)
    assert bag.parent.is_dir() and list(bag.parent.iterdir()) == []


def test_a_file_in_the_way_is_refused(tmp_path):
    blocker = tmp_path / 'file'
    blocker.write_text('x')
    with pytest.raises(BagError, match='a file is in the way'):
        check_bag_folder(blocker / 'b.mcap')
    assert sorted(p.name for p in tmp_path.iterdir()) == ['file']


def test_a_full_disk_is_refused_and_the_folders_made_for_it_are_removed(tmp_path, monkeypatch):
    real_open = os.open

    def full(path, flags, mode=0o777):
        if '.apf_mission_probe' in str(path):
            raise OSError(errno.ENOSPC, 'No space left on device')
        return real_open(path, flags, mode)

    monkeypatch.setattr(os, 'open', full)
    with pytest.raises(BagError, match=r'cannot write the bag in .*: disk full'):
        check_bag_folder(tmp_path / 'made' / 'sub' / 'b.mcap')
    assert list(tmp_path.iterdir()) == []


def test_report_json_goes_beside_the_bag(tmp_path):
    where, why = write_report({'outcome': 'reached'}, tmp_path / 'b_report')
    assert where == tmp_path / 'b_report' / 'report.json' and why is None
    assert json.loads(where.read_text()) == {'outcome': 'reached'}
    assert [p.name for p in where.parent.iterdir()] == ['report.json']


def test_report_json_falls_back_to_the_temporary_folder(tmp_path, monkeypatch):
    monkeypatch.setattr(tempfile, 'tempdir', str(tmp_path / 'tmp'))  # the default fallback
    blocker = tmp_path / 'full'
    blocker.write_text('x')  # the report folder cannot be made: a file is in the way
    report_dir = blocker / 'b_report'
    where, why = write_report({'outcome': 'node failed'}, report_dir)
    assert where == tmp_path / 'tmp' / REPORT_FALLBACK / 'b_report' / 'report.json'
    assert json.loads(where.read_text())['outcome'] == 'node failed'
    assert str(report_dir) in why
    # A second report of the same name does not replace the first.
    assert fallback_report_dir(report_dir) != where.parent


def test_no_report_anywhere_is_said_and_leaves_no_partial_file(tmp_path, monkeypatch):
    blocker = tmp_path / 'file'
    blocker.write_text('x')
    monkeypatch.setattr(tempfile, 'tempdir', str(blocker))
    where, why = write_report({'a': 1}, blocker / 'r')
    assert where is None and why.count('file') >= 2
    assert sorted(p.name for p in tmp_path.iterdir()) == ['file']


def test_a_node_whose_log_cannot_be_written_still_tells_why_it_stopped(tmp_path, monkeypatch):
    monkeypatch.setattr(mission_launch, 'find_executable', lambda pkg, name: sys.executable)
    blocker = tmp_path / 'file'
    blocker.write_text('x')
    script = (
        "import sys; print('starting', flush=True); "
        "print('python: /bags/b.mcap: disk full (no space left on device)', file=sys.stderr); "
        'sys.exit(1)'
    )
    proc = NodeProcess(NodeCommand('rec', 'x', 'python', ['-c', script]), blocker / 'r.log')
    deadline = time.monotonic() + 30.0
    while proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.05)
    codes = stop_processes([proc], grace=1.0)
    assert codes['rec'] == 1
    assert proc.log_error and 'r.log' in proc.log_error
    assert proc.error_line() == '/bags/b.mcap: disk full (no space left on device)'
    assert proc.log_tail().splitlines()[0] == 'starting'
