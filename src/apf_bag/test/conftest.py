"""Fixtures for the recorder/analysis tests: an rclpy context per test, spin helpers."""

from __future__ import annotations

from collections.abc import Callable

import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor

from apf_common.testing import spin_until as spin_executor_until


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
        return spin_executor_until(executor, condition, timeout)

    return spin
