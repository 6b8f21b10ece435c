"""The node entry point's held start: a node started by a runner that first looks at the
graph joins it only on the runner's start line."""

import os

from apf_common.node_main import READY_LINE, START_LINE, wait_for_start


def pipe_with(data: bytes, close: bool = True) -> int:
    read, write = os.pipe()
    os.write(write, data)
    if close:
        os.close(write)
    return read


def test_the_start_line_starts_the_node(capsys):
    fd = pipe_with(f'{START_LINE}\n'.encode(), close=False)
    try:
        assert wait_for_start(stdin=fd)
    finally:
        os.close(fd)
    assert capsys.readouterr().out == READY_LINE + '\n'  # what the runner waits for


def test_the_end_of_the_input_or_another_line_does_not():
    for data in (b'', b'start', b'stop\n', b'starting\n'):
        fd = pipe_with(data)
        try:
            assert not wait_for_start(stdin=fd), data
        finally:
            os.close(fd)


def test_a_stop_request_ends_the_wait_without_starting():
    read, write = os.pipe()  # nothing ever comes: only the stop flag ends the wait
    looks = []

    def stop() -> bool:
        looks.append(1)
        return len(looks) > 2

    try:
        assert not wait_for_start(stop, stdin=read)
        assert len(looks) == 3
    finally:
        os.close(read)
        os.close(write)


def test_the_spin_loop_is_profiled_only_when_asked(tmp_path, monkeypatch):
    import pstats

    from apf_common.node_main import PROFILE_VARIABLE, profiled

    monkeypatch.delenv(PROFILE_VARIABLE, raising=False)
    with profiled('quiet_node'):
        sum(range(1000))
    assert not list(tmp_path.iterdir())
    monkeypatch.setenv(PROFILE_VARIABLE, str(tmp_path / 'prof'))
    with profiled('busy_node'):
        sorted(range(1000), key=lambda v: -v)
    (written,) = (tmp_path / 'prof').iterdir()
    assert written.name == f'busy_node-{os.getpid()}.prof'
    assert pstats.Stats(str(written)).total_calls > 1000  # the key function, at least
