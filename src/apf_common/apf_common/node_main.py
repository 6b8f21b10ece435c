"""The entry point every node executable shares: --help, spin, clean exit."""

from __future__ import annotations

import sys
from collections.abc import Callable, Iterable, Sequence

import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.impl.implementation_singleton import rclpy_implementation
from rclpy.node import Node

from apf_common.params import ParameterError, ParamSpec, format_help


def wants_help(argv: Sequence[str]) -> bool:
    """True when --help/-h comes before any --ros-args section."""
    for arg in argv[1:]:
        if arg == '--ros-args':
            return False
        if arg in ('-h', '--help'):
            return True
    return False


def run_node(
    make_node: Callable[[], Node],
    executable: str,
    summary: str,
    specs: Iterable[ParamSpec],
    argv: Sequence[str] | None = None,
) -> int:
    """Create the node, spin it until SIGINT/SIGTERM, and return the exit status.

    0 on a clean stop (SIGINT or SIGTERM); 2 when a parameter is refused at start-up,
    with a one-line message that names it (no traceback).
    """
    argv = list(sys.argv if argv is None else argv)
    if wants_help(argv):
        print(format_help(executable, summary, specs))
        return 0
    rclpy.init(args=argv)
    node = None
    try:
        node = make_node()
        # spin_once in a loop, not rclpy.spin: inside a long wait rclpy sometimes misses
        # SIGTERM (seen in about 1 run in 20), and the loop re-checks rclpy.ok() often.
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        while rclpy.ok():
            executor.spin_once(timeout_sec=0.1)
    except ParameterError as err:
        print(f'{executable}: {err}', file=sys.stderr)
        return 2
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except rclpy_implementation.RCLError:
        # A signal that lands while rclpy builds its wait set invalidates the context
        # mid-call; that is a shutdown, not a failure.
        if rclpy.ok():
            raise
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return 0
