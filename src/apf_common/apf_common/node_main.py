"""The entry point every node executable shares: --help, the command line checked before
ROS starts, spin, clean exit.

Exit status: 0 on a clean stop (SIGINT or SIGTERM) and after ``--help`` or a
``--check-params`` that found nothing wrong; 2 when the command line is refused (a
malformed ``--ros-args`` section, an unreadable parameter file, a parameter the node
does not declare, a value of the wrong type or out of its range), with one line on
stderr that names it and nothing started; or the status a node sets in ``exit_code``.
No node outlives its stop: a SIGTERM during it terminates the process at once (killed by
that signal; a further SIGINT is the same stop), and a stop that takes longer than
:data:`STOP_LIMIT_S` ends with status 1; either way every thread's stack goes to stderr
first.
"""

from __future__ import annotations

import contextlib
import ctypes
import faulthandler
import io
import json
import os
import select
import signal
import sys
import time
from collections.abc import Callable, Iterable, Iterator, Sequence
from types import FrameType

import rclpy
from rclpy.duration import Duration
from rclpy.exceptions import InvalidParameterTypeException, InvalidParameterValueException
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.signals import SignalHandlerOptions

from apf_common.dds import use_discovery_profile
from apf_common.executors import make_executor
from apf_common.hosted_nodes import HostedNode, parse_hosted
from apf_common.params import ParameterError, ParamSpec, check_overrides, format_help
from apf_common.ros_args import NodeArguments, Override, RosArgsError, parse_node_arguments
from apf_common.safe_yaml import excerpt

SPIN_SLICE = 0.05  # s: how long one spin_once may block before the stop flag is looked at
# s, wall: at most this long a stopping node waits for its reliable readers to acknowledge
# what it published (wait_for_acknowledgments), in all its publishers together.
ACK_WAIT_S = 2.0
# s, wall: the longest a node process may take from the end of its spin to its exit (its
# teardown and the interpreter's, where the DDS participant goes); then faulthandler writes
# every thread's stack to stderr and the process exits with status 1.
STOP_LIMIT_S = 20.0
# Wall s between two lines of a warning that a peer on the graph can trigger at will (a bad
# plan, goal or command): rclpy's ``throttle_duration_sec``, so a flood gives one line per
# period, with the count so far in it, not one per message.
WARN_THROTTLE_S = 5.0
EXIT_BAD_INPUT = 2
CHECK_PARAMS = '--check-params'
# Alone after the program: print the type of each declared parameter (JSON: name -> float,
# int, bool or str) and start nothing; a launcher that writes -p values reads it
# (apf_mission gives an integer meant for a double as a double).
PARAM_TYPES = '--param-types'
# A runner that starts its nodes before it has looked at the graph (apf_mission) sets this
# variable to 1 in their environment: the node then imports everything and checks its
# command line, but joins the graph (rclpy.init) only once START_LINE comes on its stdin.
HOLD_VARIABLE = 'APF_HOLD_UNTIL_START'
# A launcher that the nodes must not outlive (mission.launch.py) sets this variable to its
# pid in their environment: each asks the kernel for a SIGTERM when its parent dies
# (stop_with_launcher), since `ros2 launch` itself dies at once of a SIGTERM.
LAUNCHER_VARIABLE = 'APF_LAUNCHER_PID'
PR_SET_PDEATHSIG = 1  # prctl(2)
PID_MAX = 2**22  # the largest pid Linux gives (/proc/sys/kernel/pid_max at most)
PROFILE_VARIABLE = 'APF_PROFILE_DIR'  # profiled(): where the spin loop's statistics go
START_LINE = 'start'
# What a held process prints (stdout) once it waits for START_LINE: its imports are done.
READY_LINE = 'held: imports done, waiting for the start line'


def wants_help(argv: Sequence[str]) -> bool:
    """True when --help/-h comes before any --ros-args section."""
    for arg in argv[1:]:
        if arg == '--ros-args':
            return False
        if arg in ('-h', '--help'):
            return True
    return False


def split_ros_args(argv: Sequence[str]) -> tuple[list[str], list[str]]:
    """(a tool's own arguments, the ROS arguments starting at --ros-args)."""
    argv = list(argv)
    if '--ros-args' in argv:
        index = argv.index('--ros-args')
        return argv[:index], argv[index:]
    return argv, []


def check_command_line(
    argv: Sequence[str], node_name: str, specs: Iterable[ParamSpec]
) -> NodeArguments:
    """Read ``argv`` (with the program name) as rcl will, and check every parameter it
    gives node ``node_name`` against ``specs``: unknown names, types, ranges, choices.

    Raises :class:`RosArgsError` or :class:`ParameterError` with one line; nothing of ROS
    is started, so this is what ``--check-params`` runs (``apf_mission`` uses it to check
    a node's command line before it starts anything).
    """
    arguments = parse_node_arguments(argv[1:])
    specs = list(specs)
    arguments.own, hosted = parse_hosted(arguments.own)
    if not hosted:
        check_overrides(node_name, specs, arguments.overrides(node_name))
    for node in hosted:
        given = list(arguments.overrides(node_name, node.namespace))
        given += [Override(k, v, node.source()) for k, v in node.params.items()]
        try:
            check_overrides(f'{node.namespace}/{node_name}', specs, given)
        except ParameterError as err:
            raise ParameterError(f'{node.namespace}/{node_name}: {err}') from None
    arguments.hosted = hosted
    return arguments


def _check_only(own: Sequence[str]) -> bool:
    """True for ``--check-params``; any other argument outside --ros-args is refused."""
    for arg in own:
        if arg != CHECK_PARAMS:
            raise RosArgsError(
                f'unknown argument {excerpt(arg)}: a node takes --help, {CHECK_PARAMS} and '
                '--ros-args -p NAME:=VALUE --params-file FILE -r FROM:=TO'
            )
    return CHECK_PARAMS in own


_active_stop: StopFlag | None = None


def held() -> bool:
    """True when this process was started to wait for :data:`START_LINE`
    (:data:`HOLD_VARIABLE`)."""
    return os.environ.get(HOLD_VARIABLE) == '1'


def wait_for_start(stop: Callable[[], bool] = lambda: False, stdin: int | None = None) -> bool:
    """Print :data:`READY_LINE`, then block until :data:`START_LINE` arrives on ``stdin``
    (a file descriptor; default this process's standard input). False when the input
    ends without it (the runner refused to start the mission, or died) or when
    ``stop()`` turns true (SIGINT, SIGTERM): then the process must exit without joining
    the graph. Looks at ``stop`` every SPIN_SLICE."""
    fd = sys.stdin.fileno() if stdin is None else stdin
    print(READY_LINE, flush=True)
    line = b''
    while not stop():
        readable, _, _ = select.select([fd], [], [], SPIN_SLICE)
        if not readable:
            continue
        chunk = os.read(fd, 64)
        if not chunk:
            return False
        line += chunk
        if b'\n' in line:
            return line.split(b'\n', 1)[0].strip() == START_LINE.encode()
    return False


def stop_requested() -> bool:
    """True once SIGINT or SIGTERM reached the running :func:`run_node`: a long
    computation inside a callback (a plan) checks it to give up early, since the spin
    loop only sees the flag between callbacks."""
    return bool(_active_stop)


STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)


class StopFlag:
    """The first SIGINT or SIGTERM sets a flag that the spin loop checks between slices;
    a SIGTERM after that ends the process at once, whatever it is doing.

    rclpy's own handlers shut the context down from inside the signal, which can land in
    the middle of a callback or while a wait set is built (an RCLError or a traceback
    instead of a clean exit; docs/interfaces.md, 'Executors and stopping'). Here the
    signal only sets the flag, and the node is torn down in order after the current slice.

    A Python signal handler runs only when the main thread runs Python code: a stop stuck
    in C (a DDS teardown that never returns) would take every later signal into a handler
    that never runs, and only SIGKILL would end it. So the first signal also gives SIGTERM
    back to the kernel's default (terminate), behind faulthandler: a launcher's escalation
    to SIGTERM first writes every thread's stack to stderr (where the stop was stuck, in
    the node's log), then terminates the process. A further SIGINT is the same stop (a
    non-interactive ``ros2 launch`` sends one after the terminal's, to the same process):
    ignored by the kernel, so that it cannot end the process while the interpreter exits
    either (Python hands its own handlers back to the default first).
    """

    def __init__(self) -> None:
        self.signum: int | None = None
        self._previous: dict[int, object] = {}
        self._outer: StopFlag | None = None

    def __enter__(self) -> StopFlag:
        global _active_stop
        for sig in STOP_SIGNALS:
            self._previous[sig] = signal.signal(sig, self._handle)
        self._outer = _active_stop
        _active_stop = self
        return self

    def _handle(self, signum: int, _frame: FrameType | None) -> None:
        if self.signum is not None:
            return  # the stop is under way
        self.signum = signum
        signals_while_stopping()

    def __exit__(self, *_exc: object) -> None:
        """The handlers before, unless a signal came: the process is then on its way out
        (:func:`signals_while_stopping`)."""
        global _active_stop
        _active_stop = self._outer
        if self.signum is not None:
            return
        for sig, handler in self._previous.items():
            signal.signal(sig, handler)

    def __bool__(self) -> bool:
        return self.signum is not None


def signals_while_stopping() -> None:
    """For a process that took its first stop signal and is stopping (:class:`StopFlag`):
    from now on a SIGINT is the same stop (ignored, also while the interpreter exits) and a
    SIGTERM terminates the process at once, whatever its main thread does, after
    faulthandler wrote every thread's stack to stderr."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    with contextlib.suppress(AttributeError, ValueError, OSError, io.UnsupportedOperation):
        # A stderr without a file descriptor: the kernel's default alone.
        faulthandler.register(signal.SIGTERM, file=sys.__stderr__, all_threads=True, chain=True)


def stop_with_launcher() -> None:
    """With :data:`LAUNCHER_VARIABLE` set: a SIGTERM (a clean stop) when this process's
    parent dies, from the kernel (Linux's PR_SET_PDEATHSIG); at once when the launcher is
    gone already. Call it with the stop signals handled (:class:`StopFlag`)."""
    try:
        launcher = int(os.environ.get(LAUNCHER_VARIABLE, ''))
    except ValueError:
        return
    if not 1 < launcher <= PID_MAX:
        return  # no launcher's pid (0, -1: groups to kill(2); 1: init)
    with contextlib.suppress(OSError, AttributeError):
        ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, int(signal.SIGTERM))
    try:
        os.kill(launcher, 0)
    except ProcessLookupError:  # it died before the request above
        os.kill(os.getpid(), signal.SIGTERM)
    except OSError:  # not ours to signal: alive
        pass


@contextlib.contextmanager
def profiled(executable: str) -> Iterator[None]:
    """With ``APF_PROFILE_DIR`` set: the block under cProfile, its statistics written to
    ``<APF_PROFILE_DIR>/<executable>-<pid>.prof`` (read them with ``pstats``); otherwise
    nothing. For measuring where a node's time goes in a mission (the variable is
    inherited by the nodes ``apf_mission`` starts)."""
    folder = os.environ.get(PROFILE_VARIABLE)
    if not folder:
        yield
        return
    import cProfile

    profile = cProfile.Profile()
    profile.enable()
    try:
        yield
    finally:
        profile.disable()
        with contextlib.suppress(OSError):
            os.makedirs(folder, exist_ok=True)
            profile.dump_stats(os.path.join(folder, f'{executable}-{os.getpid()}.prof'))


def run_node(
    make_node: Callable[[], Node],
    executable: str,
    summary: str,
    specs: Iterable[ParamSpec],
    argv: Sequence[str] | None = None,
    *,
    node_name: str,
) -> int:
    """Check the command line, create the node, spin it until SIGINT/SIGTERM, and return
    the exit status (module docstring).

    ``node_name``: the name ``make_node`` gives the node, before any ``__node`` remap
    (the parameter file sections that apply to it are found with it). The command line is
    checked (:func:`check_command_line`) before ROS starts: a refusal is one line on
    stderr naming what is wrong and status 2 (no traceback); so is a parameter the node
    itself refuses at start-up (:class:`ParameterError`). A node that sets its
    ``exit_code`` attribute (not None) ends the spin and exits with that status. Started
    held (:data:`HOLD_VARIABLE`), the node joins the graph only on :data:`START_LINE`
    (:func:`wait_for_start`), and exits 0 without joining it when its input ends first.
    """
    argv_given = argv is not None  # None: this process's own command line (a node process)
    argv = list(sys.argv if argv is None else argv)
    specs = list(specs)
    answered, hosted = _answer_before_ros(argv, executable, summary, specs, node_name)
    if answered is not None:
        return answered
    # A crash inside the C layers (DDS, the executor) prints the Python stack to stderr,
    # which is the node's log. A stderr with no file descriptor (a test capturing it)
    # cannot take it.
    with contextlib.suppress(io.UnsupportedOperation):
        faulthandler.enable()
    use_discovery_profile()
    with StopFlag() as stop:
        stop_with_launcher()
        if held() and not wait_for_start(lambda: bool(stop)):
            return 0  # never joined the graph
        if stop:
            return 0  # stopped before it joined the graph: it never does
        try:
            rclpy.init(args=argv, signal_handler_options=SignalHandlerOptions.NO)
        except Exception as err:  # what rcl refuses that the check above let through
            print(f'{executable}: ROS refused the command line: {_one_line(err)}', file=sys.stderr)
            return EXIT_BAD_INPUT
        return _spin(make_node, executable, stop, argv_given, hosted)


def _answer_before_ros(
    argv: list[str], executable: str, summary: str, specs: list[ParamSpec], node_name: str
) -> tuple[int | None, list[HostedNode]]:
    """The exit status of a command line answered without ROS (--help, --param-types,
    --check-params, a refused one), None when the node is to start; and the nodes to
    host (empty: the one node)."""
    if wants_help(argv):
        print(format_help(executable, summary, specs))
        return 0, []
    if argv[1:] == [PARAM_TYPES]:
        print(json.dumps({spec.name: type(spec.default).__name__ for spec in specs}))
        return 0, []
    try:
        arguments = check_command_line(argv, node_name, specs)
        check_only = _check_only(arguments.own)
    except (RosArgsError, ParameterError) as err:
        print(f'{executable}: {err}', file=sys.stderr)
        return EXIT_BAD_INPUT, []
    return (0 if check_only else None), arguments.hosted


def _spin(
    make_node: Callable[..., Node],
    executable: str,
    stop: StopFlag,
    argv_given: bool,
    hosted: Sequence[HostedNode] = (),
) -> int:
    """Create the node (or the ``hosted`` nodes, one per namespace) and spin it until the
    stop, its ``exit_code`` (every hosted node's: then the highest) or the context's end;
    then tear it down in order. Returns the exit status."""
    nodes: list[Node] = []
    executor = None
    where = ''
    try:
        for host in hosted or (None,):
            where = '' if host is None else f'{host.namespace}: '
            nodes.append(make_node() if host is None else make_node(**_node_options(host)))
        where = ''
        executor = make_executor()
        for node in nodes:
            executor.add_node(node)
        with profiled(executable):
            while not stop and rclpy.ok() and _exit_code(nodes) is None:
                executor.spin_once(timeout_sec=SPIN_SLICE)
        code = _exit_code(nodes)
        if code is not None:
            return code
    except ParameterError as err:
        print(f'{executable}: {where}{err}', file=sys.stderr)
        return EXIT_BAD_INPUT
    except (InvalidParameterTypeException, InvalidParameterValueException) as err:
        print(
            f'{executable}: {where}parameter refused by rclpy: {_one_line(err)}',
            file=sys.stderr,
        )
        return EXIT_BAD_INPUT
    except ExternalShutdownException:
        pass
    finally:
        _tear_down(nodes, executor, argv_given)
    return 0


def _node_options(host: HostedNode) -> dict:
    """What :class:`rclpy.node.Node` takes to be the hosted node ``host``."""
    overrides = [Parameter(name, value=value) for name, value in host.params.items()]
    return {'namespace': host.namespace, 'parameter_overrides': overrides}


def _exit_code(nodes: Sequence[Node]) -> int | None:
    """The status once every node has set its ``exit_code``: the highest; else None."""
    codes = [getattr(node, 'exit_code', None) for node in nodes]
    if not codes or any(code is None for code in codes):
        return None
    return max(int(code) for code in codes)


def _tear_down(nodes: Sequence[Node], executor, argv_given: bool) -> None:
    """The stop, bounded (:data:`STOP_LIMIT_S`): the nodes off the executor, the readers'
    acknowledgements awaited, the nodes destroyed, ROS shut down."""
    _bound_the_stop()
    if executor is not None:
        for node in nodes:
            # First take the node's entities off the executor: the EventsExecutor
            # sets a listener on each, which DDS may still call (a peer vanishing
            # at the same moment) while the node is destroyed; seen as a
            # segmentation fault in destroy_node.
            with contextlib.suppress(Exception):
                executor.remove_node(node)
        executor.shutdown()
    end = time.monotonic() + ACK_WAIT_S
    for node in nodes:
        wait_for_readers(node, max(end - time.monotonic(), 0.0))
    for node in nodes:
        node.destroy_node()
    rclpy.try_shutdown()
    if argv_given:
        faulthandler.cancel_dump_traceback_later()  # in-process: the caller goes on


def _bound_the_stop() -> None:
    """From now on the process has :data:`STOP_LIMIT_S` to exit (module docstring)."""
    with contextlib.suppress(AttributeError, ValueError, OSError, io.UnsupportedOperation):
        faulthandler.dump_traceback_later(STOP_LIMIT_S, exit=True, file=sys.__stderr__)


def wait_for_readers(node: Node, timeout_s: float) -> bool:
    """Wait until every reliable reader has acknowledged all that ``node`` published, or
    ``timeout_s`` (wall) in all; True when all did.

    A reliable writer's unacknowledged samples die with it: a recorder that lags (a
    loaded machine) would miss the last of the flight if the simulator just exited.
    A reader that vanished without a word (SIGKILL) is waited for until the timeout."""
    end = time.monotonic() + timeout_s
    acked = True
    for publisher in list(node.publishers):
        left = end - time.monotonic()
        try:
            acked = publisher.wait_for_all_acked(Duration(seconds=max(left, 0.0))) and acked
        except Exception:  # a publisher destroyed meanwhile, or rmw refusing: no wait
            continue
    return acked


def _one_line(err: Exception) -> str:
    text = ' '.join(str(err).split())
    return text if len(text) <= 300 else text[:297] + '...'
