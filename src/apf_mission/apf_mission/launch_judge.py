"""What ends ``mission.launch.py``, with which exit status and which one line (no ROS, no
``launch``: the launch file feeds it and does what it answers, so this is tested alone).

The launch file tells it of every node's output, of every node's exit and of a Ctrl-C;
:meth:`LaunchJudge.on_exit` and :meth:`LaunchJudge.on_interrupt` answer with a
:class:`LaunchEnd` when the launch must end now (the first answer sticks), None to go on:

- every vehicle's mission monitor reported its verdict (its ``mission <phase>: <reason>``
  line, :func:`apf_common.contracts.mission_status.verdict_line`) and exited: 0 when every one
  reported ``reached``, else 1 (collided or timed out);
- a monitor reported ``failed`` (sim time stalled while flying): 3 at once;
- any other exit of a node before that (a crash, a kill, a refused parameter, a monitor
  that exits without a verdict): 3, naming the node, its status (or signal) and its
  last one-line error; 2 when the node refused its command line (its status 2);
- a Ctrl-C (or SIGTERM) of the launch: 130.

The statuses are ``apf_mission``'s (docs/mission.md, 'Exit status'). Exits after the end
are the stop of the others and change nothing.
"""

from __future__ import annotations

import math
import re
import signal
from collections.abc import Iterable, Mapping
from dataclasses import dataclass

from apf_common.contracts.mission_status import FAILED, REACHED, parse_verdict_line
from apf_mission.mission_core import EXIT_BAD_INPUT, Outcome

EXIT_REACHED = Outcome.REACHED.exit_code
EXIT_NOT_REACHED = Outcome.COLLIDED.exit_code
EXIT_NODE_FAILED = Outcome.NODE_FAILED.exit_code
EXIT_INTERRUPTED = Outcome.INTERRUPTED.exit_code
LINE_LIMIT = 300  # characters of a node's own line quoted in the end's line
BUFFER_LIMIT = 65536  # characters of a node's unfinished output line kept


@dataclass(frozen=True)
class LaunchEnd:
    """Why the launch ends: its exit status and the one line that says so."""

    status: int
    line: str


@dataclass(frozen=True)
class LaunchArguments:
    """The launch arguments ``mission.launch.py`` reads itself, checked."""

    record: bool
    lockstep: bool
    rate: float


def read_arguments(values: Mapping[str, str]) -> LaunchArguments:
    """``record``, ``use_lockstep`` and ``rate`` from the launch arguments' text; raises
    ValueError with one line naming the argument when one is not what it must be."""
    rate_text = values['rate'].strip()
    try:
        rate = float(rate_text)
    except ValueError:
        raise ValueError(f'rate:={_quoted(rate_text)}: expected a number') from None
    if not math.isfinite(rate) or rate < 0.0:
        raise ValueError(
            f'rate:={_quoted(rate_text)}: expected a finite number >= 0 (sim seconds per '
            'wall second; 0: as fast as the machine allows)'
        )
    return LaunchArguments(
        record=_flag('record', values['record']),
        lockstep=_flag('use_lockstep', values['use_lockstep']),
        rate=rate,
    )


def _flag(name: str, text: str) -> bool:
    value = text.strip().lower()
    if value not in ('true', 'false'):
        raise ValueError(f'{name}:={_quoted(text)}: expected true or false')
    return value == 'true'


def _quoted(text: str) -> str:
    """``text`` for a one-line message: control characters escaped, at most 60 characters."""
    shown = ''.join(c if c.isprintable() else repr(c)[1:-1] for c in text)
    return shown if len(shown) <= 60 else shown[:57] + '...'


class NodeOutput:
    """One node's output, cut into lines: its last one-line error (``<executable>: ...``,
    how the project's commands say why they exit) and its last verdict line."""

    def __init__(self, executable: str) -> None:
        self.prefix = f'{executable}: '
        self.error: str | None = None
        self.verdict: tuple[str, str] | None = None
        # Each logger's last verdict ('' a line without one): a process that hosts every
        # vehicle's monitor has one per vehicle ('uav1/mission_monitor').
        self.verdicts: dict[str, tuple[str, str]] = {}
        self._rest = ''

    def feed(self, data: bytes | str) -> None:
        text = data.decode('utf-8', 'replace') if isinstance(data, bytes) else data
        *lines, rest = (self._rest + text).split('\n')
        self._rest = rest[-BUFFER_LIMIT:]
        for line in lines:
            self._line(line)

    def finish(self) -> None:
        """The output ended: its unfinished last line counts too."""
        if self._rest:
            self._line(self._rest)
            self._rest = ''

    def _line(self, line: str) -> None:
        line = line.rstrip('\r')
        at = line.find(self.prefix)
        if at >= 0:
            self.error = _quoted_line(line[at + len(self.prefix) :])
        verdict = parse_verdict_line(line)
        if verdict is not None:
            self.verdict = verdict
            logger = _LOGGER.search(line)
            self.verdicts[logger.group(1).replace('.', '/') if logger else ''] = verdict


# The logger of an rclpy log line: '[INFO] [1766412345.1] [uav1.mission_monitor]: ...'.
_LOGGER = re.compile(r'\[([A-Za-z_][A-Za-z0-9_.]*)\]: ')


def _quoted_line(text: str) -> str:
    shown = ''.join(c if c.isprintable() else ' ' for c in text).strip()
    return shown if len(shown) <= LINE_LIMIT else shown[: LINE_LIMIT - 3] + '...'


def exit_text(returncode: int | None) -> str:
    """``status 2``, ``SIGKILL`` (a negative status: killed by that signal)."""
    if returncode is None:
        return 'an unknown status'
    if returncode < 0:
        try:
            return signal.Signals(-returncode).name
        except ValueError:
            return f'signal {-returncode}'
    return f'status {returncode}'


class LaunchJudge:
    """Decides when ``mission.launch.py`` ends (module docstring).

    ``nodes``: every node the launch starts, by its display name (``uav1/quad_controller``),
    with its executable; all are needed by the mission. ``monitors``: the names of those
    that are mission monitors (one per vehicle, or one process hosting every vehicle's);
    ``vehicles``: the verdicts awaited (default: one per monitor)."""

    def __init__(
        self, nodes: Mapping[str, str], monitors: Iterable[str], vehicles: int | None = None
    ) -> None:
        self.monitors = [name for name in monitors]
        self.expected = len(self.monitors) if vehicles is None else vehicles
        unknown = [name for name in self.monitors if name not in nodes]
        if unknown:
            raise ValueError(f'monitors not among the nodes: {", ".join(unknown)}')
        self.output = {name: NodeOutput(executable) for name, executable in nodes.items()}
        self.verdicts: dict[str, tuple[str, str]] = {}
        self.end: LaunchEnd | None = None

    def on_output(self, name: str, data: bytes | str) -> None:
        """A piece of node ``name``'s stdout or stderr."""
        self.output[name].feed(data)

    def on_exit(self, name: str, returncode: int | None) -> LaunchEnd | None:
        """Node ``name`` exited with ``returncode`` (negative: killed by that signal)."""
        output = self.output[name]
        output.finish()
        if self.end is not None:
            return None
        if name in self.monitors and output.verdicts:
            for logger, verdict in output.verdicts.items():
                # A hosted vehicle's monitor by its namespaced logger, else the process.
                end = self._verdict(logger if '/' in logger else name, verdict)
                if end is not None:
                    return end
            return None
        why = f'{name} exited with {exit_text(returncode)}'
        if name in self.monitors:
            why += ' before its verdict'
        status = EXIT_NODE_FAILED
        if returncode == EXIT_BAD_INPUT:
            status = EXIT_BAD_INPUT  # it refused its command line: nothing was flown
        if output.error:
            why += f': {output.error}'
        return self._decide(status, f'mission failed: {why}')

    def on_interrupt(self, what: str = 'SIGINT') -> LaunchEnd | None:
        """The launch was interrupted (``what``: the signal, as the user would say it)."""
        return self._decide(
            EXIT_INTERRUPTED, f'mission interrupted by {what}: stopping every node'
        )

    def _verdict(self, name: str, verdict: tuple[str, str]) -> LaunchEnd | None:
        phase, reason = verdict
        if phase == FAILED:
            return self._decide(EXIT_NODE_FAILED, f'mission failed: {name}: {reason}')
        self.verdicts[name] = verdict
        if len(self.verdicts) < self.expected:
            return None
        if self.expected == 1:
            phase, reason = verdict
            status = EXIT_REACHED if phase == REACHED else EXIT_NOT_REACHED
            return self._decide(status, f'mission {phase}: {reason}')
        missed = [(n, p, r) for n, (p, r) in self.verdicts.items() if p != REACHED]
        if not missed:
            return self._decide(
                EXIT_REACHED, f'mission reached: all {self.expected} vehicles reached'
            )
        parts = '; '.join(f'{n} {p} ({r})' for n, p, r in missed)
        return self._decide(EXIT_NOT_REACHED, f'mission not reached: {parts}')

    def _decide(self, status: int, line: str) -> LaunchEnd | None:
        if self.end is not None:
            return None
        self.end = LaunchEnd(status, line)
        return self.end

    def exit_status(self, launch_status: int = 0) -> int:
        """What the launch process exits with: the end's status, or ``launch_status`` (the
        ``launch`` package's own: 1 after an error) when no end was decided or the end
        said 0 while ``launch`` saw an error."""
        if self.end is None or self.end.status == EXIT_REACHED:
            return launch_status
        return self.end.status
