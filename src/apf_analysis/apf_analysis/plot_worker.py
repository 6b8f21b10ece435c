"""Plots drawn in processes of their own, started ahead of the data.

Importing matplotlib and drawing its first figure costs more than the analysis of a
mission's bag. A caller that will want plots starts :class:`PlotWorkers` early (the
mission runner: as it releases the nodes, so the import runs during the start gate):
each worker process imports matplotlib, draws a small figure off screen
(:func:`apf_analysis.plots.warm_up`) and waits on its standard input.
:meth:`PlotWorkers.draw` then hands every worker the decoded flight (pickled: the
caller's own data, through a pipe) and its share of the figures (:func:`default_groups`:
all of them, or two shares drawn side by side where there are more than two cores). This
module itself does not import matplotlib; only the worker processes do
(``python -m apf_analysis.plot_worker``).
"""

from __future__ import annotations

import contextlib
import json
import os
import pickle
import subprocess
import sys
import threading
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:  # not imported at run time: the caller has the module already
    from apf_analysis.analyze import FlightData

# The figures of apf_analysis.plots.FIGURES in one worker, or split in two about equal
# shares (the field, with its obstacles, is the largest) where there are cores to spare:
# each worker pays matplotlib's import, which on two shared cores costs more than the
# drawing it saves.
ALL_FIGURES: tuple[tuple[str, ...], ...] = (
    ('field.png', 'position_error.png', 'altitude.png', 'rotor_speeds.png'),
)
SPLIT: tuple[tuple[str, ...], ...] = (
    ('field.png', 'position_error.png'),
    ('altitude.png', 'rotor_speeds.png'),
)


def default_groups() -> tuple[tuple[str, ...], ...]:
    """Two workers on a machine of more than two cores, else one."""
    return SPLIT if (os.cpu_count() or 1) > 2 else ALL_FIGURES


DRAW_TIMEOUT = 120.0  # wall s for one worker's figures


class PlotWorkers:
    """Worker processes, one per group of figures, started at construction."""

    def __init__(self, groups: Sequence[Sequence[str]] | None = None) -> None:
        self.groups = [tuple(group) for group in (groups or default_groups())]
        self._procs: list[subprocess.Popen | None] = []
        for _ in self.groups:
            try:
                proc = subprocess.Popen(
                    [sys.executable, '-m', 'apf_analysis.plot_worker'],
                    stdin=subprocess.PIPE,
                    stdout=subprocess.PIPE,
                    stderr=subprocess.PIPE,
                )
            except OSError:
                proc = None  # its figures are drawn in this process
            self._procs.append(proc)

    def draw(self, flight: FlightData, directory: str | Path) -> tuple[list[Path], list[str]]:
        """Every figure of ``flight`` in ``directory``, as
        :func:`apf_analysis.plots.write_plots` returns them (in its order). A worker that
        failed has its figures drawn here; an OSError of a worker (the folder cannot be
        written) is raised as one."""
        return self._draw({'flight': flight}, directory)

    def draw_fleet(
        self,
        flights: dict[str, FlightData],
        directory: str | Path,
        fleet: dict[str, Any] | None = None,
    ) -> tuple[list[Path], list[str]]:
        """A fleet's figures, as :func:`apf_analysis.plots.write_fleet_plots` draws them:
        each vehicle's in ``directory/<name>/``, the fleet's beside them."""
        return self._draw({'flights': flights, 'fleet': fleet}, directory)

    def _draw(self, data: dict[str, Any], directory: str | Path) -> tuple[list[Path], list[str]]:
        directory = Path(directory)
        results: list[dict[str, Any] | None] = [None] * len(self.groups)

        def run(index: int, proc: subprocess.Popen) -> None:
            job = pickle.dumps({**data, 'directory': str(directory), 'only': self.groups[index]})
            try:
                out, _ = proc.communicate(job, timeout=DRAW_TIMEOUT)
            except (subprocess.TimeoutExpired, OSError):
                proc.kill()
                proc.communicate()
                return
            with contextlib.suppress(ValueError, IndexError):
                if proc.returncode == 0:
                    results[index] = json.loads(out.decode().strip().splitlines()[-1])

        threads = []
        for index, proc in enumerate(self._procs):
            if proc is not None:
                thread = threading.Thread(target=run, args=(index, proc), daemon=True)
                thread.start()
                threads.append(thread)
        for thread in threads:
            thread.join()
        self._procs = []
        written: list[Path] = []
        skipped: list[str] = []
        for group, result in zip(self.groups, results, strict=True):
            if result is None:  # the worker failed: draw its share here
                more, missed = _write(data, directory, group)
                written += more
                skipped += missed
                continue
            if result.get('error'):
                raise OSError(result['error'])
            written += [Path(p) for p in result['written']]
            skipped += result['skipped']
        # write_plots's order (a fleet's: the fleet's figure, then vehicle by vehicle).
        order = {name: i for i, name in enumerate(name for g in self.groups for name in g)}
        written.sort(
            key=lambda p: (p.parent != directory, p.parent.name, order.get(p.name, len(order)))
        )
        return written, skipped

    def close(self) -> None:
        """End the workers that were not used (their input ends: they exit at once)."""
        procs, self._procs = self._procs, []
        for proc in procs:
            if proc is None:
                continue
            with contextlib.suppress(OSError, ValueError):
                proc.stdin.close()
            try:
                proc.wait(timeout=10.0)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
            for stream in (proc.stdout, proc.stderr):
                with contextlib.suppress(OSError, ValueError):
                    stream.close()


def _write(job: dict[str, Any], directory: str | Path, only: Sequence[str]):
    """The figures of one job (a flight's, or a fleet's) of the share ``only``."""
    from apf_analysis.plots import write_fleet_plots, write_plots

    if 'flights' in job:
        return write_fleet_plots(job['flights'], directory, only=only, fleet=job.get('fleet'))
    return write_plots(job['flight'], directory, only=only)


def main() -> int:
    """The worker: import and warm up matplotlib, then draw the one job read from stdin
    (nothing when the input ends empty) and print the result as one JSON line."""
    from apf_analysis.plots import warm_up

    warm_up()
    data = sys.stdin.buffer.read()
    if not data:
        return 0
    job = pickle.loads(data)  # written by the process that started this one
    result: dict[str, Any] = {'written': [], 'skipped': [], 'error': None}
    try:
        written, skipped = _write(job, job['directory'], job['only'])
        result.update(written=[str(p) for p in written], skipped=skipped)
    except OSError as err:
        result['error'] = err.strerror or str(err)
    print(json.dumps(result), flush=True)
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
