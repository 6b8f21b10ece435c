"""The executor every process of the stack spins: rclpy's EventsExecutor where it exists.

In the lockstep loop each control period is a DDS round trip sim -> controller -> sim, so
the cost of one executor wake-up bounds the whole mission's speed. rclpy's C++
EventsExecutor (rclpy.experimental, in Jazzy) wakes per event instead of rebuilding a wait
set of every entity on each spin. ``APF_EXECUTOR=single`` selects the classic
SingleThreadedExecutor (for comparison, or should the experimental one misbehave).
"""

from __future__ import annotations

import os

from rclpy.context import Context
from rclpy.executors import Executor, SingleThreadedExecutor


def make_executor(context: Context | None = None) -> Executor:
    """A new executor for ``context`` (the default context when None)."""
    if os.environ.get('APF_EXECUTOR', 'events') != 'single':
        try:
            from rclpy.experimental import EventsExecutor
        except ImportError:  # an rclpy without it: fall back
            pass
        else:
            return EventsExecutor(context=context)
    return SingleThreadedExecutor(context=context)
