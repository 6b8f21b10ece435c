"""Fixtures of the simulator's node tests."""

import pytest
import rclpy
from rclpy.context import Context


@pytest.fixture
def context():
    """A fresh rclpy context per test, so nodes of different tests never meet."""
    ctx = Context()
    rclpy.init(context=ctx)
    yield ctx
    rclpy.try_shutdown(context=ctx)
