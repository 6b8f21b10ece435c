"""Start and stop the mission's node processes, as a launch file would.

Each node runs as its own process (its own GIL, so the simulator, the controller and the
recorder use both cores), from the same executables ``ros2 run`` starts. Each goes into a
new session, so a Ctrl-C in the terminal reaches only ``apf_mission``, which then stops
the nodes in order (``apf_mission.mission``): the simulator, the other flight nodes, the
recorder last, so that the bag holds everything up to the end and is finalized.
"""

from __future__ import annotations

import collections
import contextlib
import json
import os
import shutil
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TextIO

import yaml

from apf_common.hosted_nodes import NODE_OPTION
from apf_common.node_main import HOLD_VARIABLE, PARAM_TYPES, READY_LINE, START_LINE


class LaunchError(RuntimeError):
    """An executable cannot be found or started."""


def find_executable(package: str, name: str) -> str:
    """The path of the console script ``name`` of ``package``.

    Looked up, in order: beside the running Python (a virtual environment's ``bin``);
    ``<prefix>/lib/<package>/<name>`` of the package's ament prefix (a colcon install,
    where ``ros2 run`` looks); the PATH.
    """
    beside = Path(sys.executable).parent / name
    if beside.is_file() and os.access(beside, os.X_OK):
        return str(beside)
    try:
        from ament_index_python.packages import PackageNotFoundError, get_package_prefix

        try:
            candidate = Path(get_package_prefix(package)) / 'lib' / package / name
            if candidate.is_file() and os.access(candidate, os.X_OK):
                return str(candidate)
        except (PackageNotFoundError, ValueError, KeyError, OSError):
            pass
    except ImportError:
        pass
    found = shutil.which(name)
    if found:
        return found
    raise LaunchError(f'cannot find the executable {name} of package {package}')


@dataclass
class NodeCommand:
    """One process: a display name, its package and executable, its arguments, and the
    namespace its node runs in ('' the root, no argument)."""

    name: str
    package: str
    executable: str
    args: list[str] = field(default_factory=list)
    params: dict[str, object] = field(default_factory=dict)
    params_files: list[str] = field(default_factory=list)
    remaps: dict[str, str] = field(default_factory=dict)
    namespace: str = ''
    # Several nodes of one role in one process (apf_common.hosted_nodes): namespace
    # (``/uav1``) -> that node's own parameters, over ``params``; empty: its one node.
    hosted: dict[str, dict[str, object]] = field(default_factory=dict)

    @property
    def node_names(self) -> list[str]:
        """The graph names of its nodes, as :func:`apf_mission.mission_guard.graph_names`
        names them (``uav1/quad_controller``)."""
        return [f'{ns.strip("/")}/{self.name}' for ns in self.hosted] or [self.name]

    def node_params(self) -> dict[str, dict[str, object]]:
        """Each of its nodes' parameters by graph name (``params`` and its own)."""
        if not self.hosted:
            return {self.name: dict(self.params)}
        return {
            name: {**self.params, **own}
            for name, own in zip(self.node_names, self.hosted.values(), strict=True)
        }

    def own_args(self) -> list[str]:
        """Its arguments before ``--ros-args``: ``args``, then each hosted node's
        ``--node NAMESPACE NAME:=VALUE ...``."""
        out = list(self.args)
        for namespace, own in self.hosted.items():
            out += [NODE_OPTION, namespace, *(f'{k}:={format_param(v)}' for k, v in own.items())]
        return out

    def argv(self, executable_path: str) -> list[str]:
        ros = ['-r', f'__ns:={self.namespace}'] if self.namespace else []
        for source, target in self.remaps.items():
            ros += ['-r', f'{source}:={target}']
        for key, value in self.params.items():
            ros += ['-p', f'{key}:={format_param(value)}']
        for path in self.params_files:
            ros += ['--params-file', path]
        return [executable_path, *self.own_args(), *(['--ros-args', *ros] if ros else [])]


def format_param(value: object) -> str:
    """A parameter value as ``-p name:=VALUE`` wants it (YAML)."""
    if isinstance(value, bool):
        return 'true' if value else 'false'
    if isinstance(value, float):
        return repr(value)  # keeps the '.', so the value stays a double
    if value == '':
        return "''"  # rcl refuses -p name:= with nothing after it
    text = str(value)
    if isinstance(value, str) and not _reads_back(text):
        # rcl reads the value as YAML: quoted, '*/...' is not an alias nor 'true' a bool.
        return "'" + text.replace("'", "''") + "'"
    return text


def _reads_back(text: str) -> bool:
    """True when YAML reads ``text`` as this very string."""
    try:
        return yaml.safe_load(text) == text
    except yaml.YAMLError:
        return False


CHECK_PARAMS = '--check-params'  # apf_common.node_main: check the command line, start nothing
CHECK_TIMEOUT = 60.0  # wall s for one check (an interpreter start and a parse)


@dataclass
class CheckResult:
    """What a node executable said of its command line: ``refusal`` is its one line
    (None: accepted); ``status`` is its exit status (2: refused)."""

    command: NodeCommand
    status: int
    refusal: str | None


def declared_types(package: str, executable: str) -> dict[str, str]:
    """The type of each parameter a node executable declares (``--param-types``: name ->
    float, int, bool or str); empty when it does not say (it is then refused at its own
    check, which names why)."""
    try:
        result = subprocess.run(
            [find_executable(package, executable), PARAM_TYPES],
            capture_output=True,
            text=True,
            errors='replace',
            timeout=CHECK_TIMEOUT,
            stdin=subprocess.DEVNULL,
        )
        types = json.loads(result.stdout) if result.returncode == 0 else {}
    except (LaunchError, OSError, ValueError, subprocess.TimeoutExpired):
        return {}
    return types if isinstance(types, dict) else {}


def check_commands(commands: Sequence[NodeCommand]) -> list[CheckResult]:
    """Ask each node executable whether it takes the command line it would be started
    with (``EXECUTABLE --check-params --ros-args ...``: the same check of the ROS
    arguments and parameters as at start-up, against the node's own parameter table,
    without ROS; docs/interfaces.md, 'Parameters'). All run at once; nothing joins the
    graph. Raises :class:`LaunchError` when an executable cannot be found or started.
    """
    running = []
    for command in commands:
        argv = command.argv(find_executable(command.package, command.executable))
        argv.insert(1, CHECK_PARAMS)
        try:
            proc = subprocess.Popen(
                argv,
                stdout=subprocess.DEVNULL,
                stderr=subprocess.PIPE,
                stdin=subprocess.DEVNULL,
                text=True,
                errors='replace',
            )
        except OSError as err:
            for _, other in running:
                other.kill()
            raise LaunchError(f'cannot start {command.executable}: {err}') from None
        running.append((command, proc))
    results = []
    for command, proc in running:
        try:
            _, err = proc.communicate(timeout=CHECK_TIMEOUT)
        except subprocess.TimeoutExpired:
            proc.kill()
            _, err = proc.communicate()
        lines = [line for line in err.splitlines() if line.strip()]
        status = proc.returncode
        refusal = None
        if status != 0:
            refusal = lines[-1] if lines else f'{command.executable} exited with status {status}'
        results.append(CheckResult(command, status, refusal))
    return results


class NodeProcess:
    """A running node; its output goes to ``log_path`` and its last lines stay in memory.

    The output comes through a pipe that a thread copies into the log file, so that a
    log that cannot be written (a full disk, an unwritable folder) costs the file only:
    :meth:`log_tail` and :meth:`error_line` still have the node's last lines (a recorder's
    reason for stopping, when the disk it records to is full).
    """

    TAIL_LINES = 200

    def __init__(
        self, command: NodeCommand, log_path: Path, env: dict | None = None, hold: bool = False
    ) -> None:
        """``hold``: the process imports and checks its command line, then waits for
        :meth:`release` before it joins the graph (``apf_common.node_main.HOLD_VARIABLE``);
        :meth:`discard` ends it without that."""
        self.command = command
        self.name = command.name
        self.log_path = Path(log_path)
        path = find_executable(command.package, command.executable)
        self.argv = command.argv(path)
        self.log_error: str | None = None  # why the log file is incomplete, if it is
        self._tail: collections.deque[str] = collections.deque(maxlen=self.TAIL_LINES)
        self._log: TextIO | None = None
        try:
            self.log_path.parent.mkdir(parents=True, exist_ok=True)
            self._log = open(self.log_path, 'w')  # noqa: SIM115 - closed in close_log()
        except OSError as err:
            self.log_error = f'cannot write {self.log_path}: {err.strerror or err}'
        environment = dict(os.environ if env is None else env)
        if hold:
            environment[HOLD_VARIABLE] = '1'
        else:
            environment.pop(HOLD_VARIABLE, None)
        self.held = hold
        self.ready = threading.Event()  # a held process printed READY_LINE
        try:
            self.proc = subprocess.Popen(
                self.argv,
                stdout=subprocess.PIPE,
                stderr=subprocess.STDOUT,
                stdin=subprocess.PIPE if hold else subprocess.DEVNULL,
                env=environment,
                start_new_session=True,
            )
        except OSError as err:
            self._close_file()
            raise LaunchError(f'cannot start {command.executable}: {err}') from None
        self._reader = threading.Thread(
            target=self._copy_output, name=f'{self.name} output', daemon=True
        )
        self._reader.start()

    def _copy_output(self) -> None:
        for raw in iter(self.proc.stdout.readline, b''):
            line = raw.decode('utf-8', 'replace')
            self._tail.append(line.rstrip('\n'))
            if line.strip() == READY_LINE:
                self.ready.set()
            log = self._log
            if log is None:
                continue
            try:
                log.write(line)
                log.flush()
            except OSError as err:
                self.log_error = f'cannot write {self.log_path}: {err.strerror or err}'
                self._close_file()
            except ValueError:  # closed by close_log() meanwhile
                pass
        self.proc.stdout.close()

    @property
    def pid(self) -> int:
        return self.proc.pid

    def release(self) -> None:
        """Let a held process join the graph (it reads the line once its imports are done)."""
        if not self.held:
            return
        self.held = False
        with contextlib.suppress(OSError, ValueError):  # it died meanwhile: poll() says so
            self.proc.stdin.write(f'{START_LINE}\n'.encode())
            self.proc.stdin.flush()
        with contextlib.suppress(OSError, ValueError):
            self.proc.stdin.close()

    def discard(self, timeout: float = 5.0) -> int | None:
        """End a held process without letting it join the graph (its input ends, so it
        exits 0; SIGKILL after ``timeout``), and remove its log file. Returns its status."""
        if self.proc.stdin is not None:
            with contextlib.suppress(OSError, ValueError):
                self.proc.stdin.close()
        try:
            self.proc.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()
        self.close_log()
        with contextlib.suppress(OSError):
            self.log_path.unlink(missing_ok=True)
        return self.proc.returncode

    def poll(self) -> int | None:
        return self.proc.poll()

    def signal(self, sig: int) -> None:
        if self.proc.poll() is None:
            with contextlib.suppress(ProcessLookupError):
                self.proc.send_signal(sig)

    def log_tail(self, lines: int = 15) -> str:
        """The node's last ``lines`` lines of output (kept in memory)."""
        return '\n'.join(list(self._tail)[-lines:])

    def error_line(self) -> str | None:
        """The node's last one-line error (``<executable>: ...``, how the project's
        commands say why they exit), without the prefix; None when it printed none."""
        prefix = f'{self.command.executable}: '
        for line in reversed(self._tail):
            if line.startswith(prefix):
                return line[len(prefix) :]
        return None

    def last_line_with(self, marker: str) -> str | None:
        """The node's last output line that holds ``marker``, from the marker on; None
        when none does."""
        for line in reversed(self._tail):
            at = line.find(marker)
            if at >= 0:
                return line[at:]
        return None

    def close_log(self) -> None:
        """After the process ended: take the rest of its output and close the log."""
        if self.proc.poll() is not None:
            self._reader.join(timeout=5.0)
        self._close_file()

    def _close_file(self) -> None:
        if self._log is not None:
            with contextlib.suppress(OSError):  # what did not fit is in log_error
                self._log.close()
            self._log = None


def stop_processes(
    processes: Sequence[NodeProcess], grace: float = 10.0, term_grace: float = 5.0
) -> dict[str, int]:
    """SIGINT every process, then SIGTERM and SIGKILL those still running after a grace.

    All of ``processes`` are signalled together and awaited together; returns each one's
    exit status (negative: killed by that signal).
    """
    for sig, wait in ((signal.SIGINT, grace), (signal.SIGTERM, term_grace), (signal.SIGKILL, 5.0)):
        running = [p for p in processes if p.poll() is None]
        if not running:
            break
        for p in running:
            p.signal(sig)
        deadline = time.monotonic() + wait
        while time.monotonic() < deadline and any(p.poll() is None for p in running):
            time.sleep(0.05)
    codes = {}
    for p in processes:
        with contextlib.suppress(subprocess.TimeoutExpired):
            p.proc.wait(timeout=5.0)
        p.close_log()
        codes[p.name] = p.proc.returncode
    return codes
