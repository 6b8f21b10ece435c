"""The entry point every node executable shares: --help, spin, clean exit."""

from __future__ import annotations

import contextlib
import faulthandler
import signal
import sys
from collections.abc import Callable, Iterable, Sequence
from types import FrameType

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions

from apf_common.executors import make_executor
from apf_common.params import ParameterError, ParamSpec, format_help

SPIN_SLICE = 0.1  # s: how long one spin_once may block before the stop flag is looked at
# Wall s between two lines of a warning that a peer on the graph can trigger at will (a bad
# plan, goal or command): rclpy's ``throttle_duration_sec``, so a flood gives one line per
# period, with the count so far in it, not one per message.
WARN_THROTTLE_S = 5.0


def wants_help(argv: Sequence[str]) -> bool:
    """True when --help/-h comes before any --ros-args section."""
    for arg in argv[1:]:
        if arg == '--ros-args':
            return False
        if arg in ('-h', '--help'):
            return True
    return False


class StopFlag:
    """SIGINT and SIGTERM set a flag that the spin loop checks between slices.

    rclpy's own handlers shut the context down from inside the signal, which can land in
    the middle of a callback or while a wait set is built (an RCLError or a traceback
    instead of a clean exit, seen about once in 20 stops). Here the signal only sets the
    flag, and the node is torn down in order after the current slice.
    """

    def __init__(self) -> None:
        self.signum: int | None = None
        self._previous: dict[int, object] = {}

    def __enter__(self) -> StopFlag:
        for sig in (signal.SIGINT, signal.SIGTERM):
            self._previous[sig] = signal.signal(sig, self._handle)
        return self

    def _handle(self, signum: int, _frame: FrameType | None) -> None:
        self.signum = signum

    def __exit__(self, *_exc: object) -> None:
        for sig, handler in self._previous.items():
            signal.signal(sig, handler)

    def __bool__(self) -> bool:
        return self.signum is not None


def run_node(
    make_node: Callable[[], Node],
    executable: str,
    summary: str,
    specs: Iterable[ParamSpec],
    argv: Sequence[str] | None = None,
) -> int:
    """Create the node, spin it until SIGINT/SIGTERM, and return the exit status.

    0 on a clean stop (SIGINT or SIGTERM); 2 when a parameter is refused at start-up,
    with a one-line message that names it (no traceback). A node that sets its
    ``exit_code`` attribute (not None) ends the spin and exits with that status.
    """
    argv = list(sys.argv if argv is None else argv)
    if wants_help(argv):
        print(format_help(executable, summary, specs))
        return 0
    # A crash inside the C layers (DDS, the executor) prints the Python stack to stderr,
    # which is the node's log. A stderr with no file behind it (pytest's capture) has
    # nowhere for it to go.
    with contextlib.suppress(ValueError, OSError):  # io.UnsupportedOperation is both
        faulthandler.enable()
    with StopFlag() as stop:
        rclpy.init(args=argv, signal_handler_options=SignalHandlerOptions.NO)
        node = None
        executor = None
        try:
            node = make_node()
            executor = make_executor()
            executor.add_node(node)
            while not stop and rclpy.ok() and getattr(node, 'exit_code', None) is None:
                executor.spin_once(timeout_sec=SPIN_SLICE)
            code = getattr(node, 'exit_code', None)
            if code is not None:
                return int(code)
        except ParameterError as err:
            print(f'{executable}: {err}', file=sys.stderr)
            return 2
        except ExternalShutdownException:
            pass
        finally:
            if executor is not None:
                if node is not None:
                    # First take the node's entities off the executor: the EventsExecutor
                    # sets a listener on each, which DDS may still call (a peer vanishing
                    # at the same moment) while the node is destroyed; seen as a
                    # segmentation fault in destroy_node.
                    with contextlib.suppress(Exception):
                        executor.remove_node(node)
                executor.shutdown()
            if node is not None:
                node.destroy_node()
            rclpy.try_shutdown()
    return 0
