"""Fixtures for the recorder/analysis tests: an rclpy context per test, spin helpers."""

from __future__ import annotations

import time
from collections.abc import Callable

import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor


@pytest.fixture
def ros_context():
    context = rclpy.context.Context()
    rclpy.init(context=context)
    try:
        yield context
    finally:
        context.try_shutdown()


@pytest.fixture
def executor(ros_context):
    executor = SingleThreadedExecutor(context=ros_context)
    yield executor
    executor.shutdown(timeout_sec=1.0)


@pytest.fixture
def spin_until(executor) -> Callable[..., bool]:
    """spin_until(condition, timeout=20.0): spin_once until condition() holds or time is up."""

    def spin(condition: Callable[[], bool], timeout: float = 20.0) -> bool:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if condition():
                return True
            executor.spin_once(timeout_sec=0.02)
        return condition()

    return spin
