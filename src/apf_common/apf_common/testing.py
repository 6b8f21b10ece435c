"""Helpers for tests that spin a ROS graph (used by the packages' tests and test/)."""

from __future__ import annotations

import time
from collections.abc import Callable

from rclpy.executors import Executor


def spin_until(
    executor: Executor, condition: Callable[[], bool], timeout: float = 20.0, step: float = 0.02
) -> bool:
    """Spin ``executor`` until ``condition()`` holds or ``timeout`` (wall s) passes.

    Returns the condition's last value, so a test asserts on it: a generous deadline
    instead of a fixed sleep keeps tests correct on a busy machine.
    """
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if condition():
            return True
        executor.spin_once(timeout_sec=step)
    return condition()
