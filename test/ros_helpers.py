"""Helpers for system tests: start node executables, spin an executor until a condition."""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

import rclpy
from rclpy.executors import SingleThreadedExecutor

from apf_common.testing import spin_until as spin_executor_until

BIN = Path(sys.executable).parent


def executable(name: str) -> str:
    """The venv's console script ``name`` (the same executable `ros2 run` would start)."""
    path = BIN / name
    return str(path) if path.exists() else shutil.which(name) or name


def start(name: str, *ros_args: str, **popen) -> subprocess.Popen:
    args = [executable(name)]
    if ros_args:
        args += ['--ros-args', *ros_args]
    return subprocess.Popen(
        args,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        env=dict(os.environ),
        **popen,
    )


def stop(
    proc: subprocess.Popen, sig: int = signal.SIGINT, timeout: float = 20.0
) -> tuple[int, str]:
    if proc.poll() is None:
        proc.send_signal(sig)
    try:
        out, _ = proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        proc.kill()
        out, _ = proc.communicate()
        return -9, out
    return proc.returncode, out


def spin_until(
    executor: SingleThreadedExecutor, condition: Callable[[], bool], timeout: float = 30.0
) -> bool:
    return spin_executor_until(executor, condition, timeout, step=0.05)


def call_service(
    executor: SingleThreadedExecutor, request: Callable, timeout: float = 30.0, retry: float = 5.0
):
    """Send ``request()`` (a service call returning a future) until it is answered.

    A service can look ready to a client before the server's reply writer has matched the
    client's reader (DDS discovery is not atomic), and that first reply is lost: resend
    every ``retry`` seconds rather than wait for an answer that cannot come.
    """
    deadline = time.monotonic() + timeout
    while True:
        future = request()
        if spin_until(executor, future.done, min(retry, deadline - time.monotonic())):
            return future.result()
        assert time.monotonic() < deadline, 'no answer in time'


class RosProbe:
    """An in-process node on its own context and executor, for tests that play a part."""

    def __init__(self, name: str) -> None:
        from rclpy.context import Context
        from rclpy.node import Node

        self.context = Context()
        rclpy.init(context=self.context)
        self.node = Node(name, context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)

    def spin_until(self, condition: Callable[[], bool], timeout: float = 30.0) -> bool:
        return spin_until(self.executor, condition, timeout)

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()
        self.context.try_shutdown()


def scenario_path(name: str) -> Path:
    """A scenario of test/scenarios/."""
    return Path(__file__).parent / 'scenarios' / f'{name}.yaml'


__all__ = [
    'RosProbe',
    'call_service',
    'executable',
    'rclpy',
    'scenario_path',
    'spin_until',
    'start',
    'stop',
]
