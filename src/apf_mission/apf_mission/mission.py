"""The mission: planner, controller, simulator and recorder together, flown to the goal.

:func:`run_mission` does what ``apf_mission`` does, as a library call (the CLI, the
system tests and the bench use it), in the phases of :class:`Mission`:

1. validate (:func:`validate`): the scenario, the bag path and the command lines, before
   anything starts;
2. launch (:meth:`Mission.check_graph`, :meth:`Mission.launch`): check that no other
   mission's nodes are on the graph (their topics would mix), while the node processes
   start held (imports done, not on the graph yet); then release them all at once: the
   recorder (``apf_record --use-sim-time``), the simulator (``lockstep:=true``,
   ``real_time_factor:=0`` by default: as fast as the machine allows), the planner (same
   scenario file), the controller and the mission monitor node (the judge); every node
   but the simulator (the clock source) gets ``use_sim_time:=true``.
   :func:`node_commands` is what ``mission.launch.py`` starts too;
3. start gate (:meth:`Mission.start_gate`): the simulator holds sim time at 0 until every
   node is subscribed to what it needs and the recorder to every flight topic (its
   ``start_gate`` parameter, :func:`start_gate_spec`), so the flight starts with every
   node matched (discovery once the loop runs flat out can take longer than a flight)
   and the bag holds it from t = 0; this phase waits until sim time moves;
4. fly (:meth:`Mission.fly`): watch with an in-process monitor node until the mission
   monitor node's verdict on ``mission/status`` (at the goal, crashed, a limit passed),
   a node dies, the flight stalls, or Ctrl-C;
5. stop (:meth:`Mission.stop`): the simulator, the controller, the planner and the
   monitor node together (SIGINT, then SIGTERM and SIGKILL after a grace), then, once
   they have left the graph, the recorder; the phase ends when the bag is finalized;
6. report (:meth:`Mission.report`): run the analysis (the plots drawn by a worker
   process started at the release), collect the exit statuses, and write the report,
   the plots and the node logs into a folder beside the bag.

This module is the run (:func:`validate`, :class:`Mission`, :func:`run_mission`) and the
package's front: what a caller needs of the other modules is importable from here too
(``__all__``). Those modules, one job each: :mod:`~apf_mission.mission_config` (what to
fly), :mod:`~apf_mission.mission_commands` (the nodes' command lines),
:mod:`~apf_mission.mission_setup` and :mod:`~apf_mission.mission_checks` (what is refused
before anything starts), :mod:`~apf_mission.mission_guard` (one mission per ROS domain),
:mod:`~apf_mission.mission_files` (the bag's folder, ``report.json``),
:mod:`~apf_mission.mission_signals` and :mod:`~apf_mission.mission_printer` (the
runner's signals and terminal), :mod:`~apf_mission.mission_result` (what a mission ended
with) and :mod:`~apf_mission.mission_report` (the analysis and the printed report).
"""

from __future__ import annotations

import contextlib
import os
import signal
import sys
import time
import traceback
from collections.abc import Callable
from typing import TYPE_CHECKING, TextIO

import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.signals import SignalHandlerOptions

from apf_common.dds import use_discovery_profile
from apf_common.untrusted import control_character, printable
from apf_mission.cpu_placement import describe, place, placement, usable_cpus
from apf_mission.mission_checks import (
    DOMAIN_VARIABLE,
    MissionConfigError,
    check_owned,
    ros_domain_id,
)
from apf_mission.mission_commands import (
    RUNNER_NODE,
    START_ORDER,
    node_commands,
    node_of,
    start_gate_spec,
)
from apf_mission.mission_config import MissionConfig, MissionSetup
from apf_mission.mission_core import (
    FleetJudge,
    FleetProgress,
    MissionJudge,
    Outcome,
    PhaseClock,
    format_fleet_progress,
    format_progress,
)
from apf_mission.mission_files import (
    MCAP_MAGIC,
    REPORT_FALLBACK,
    bag_is_finalized,
    check_bag_folder,
    fallback_report_dir,
    report_dir_for,
    write_report,
)
from apf_mission.mission_guard import (
    GRAPH_WAIT,
    MissionConflictError,
    domain_lock,
    graph_conflict,
    graph_names,
)
from apf_mission.mission_launch import (
    LaunchError,
    NodeProcess,
    stop_processes,
)
from apf_mission.mission_monitor import MissionMonitor
from apf_mission.mission_printer import Printer
from apf_mission.mission_report import ReportPhase
from apf_mission.mission_report_text import format_report
from apf_mission.mission_result import (
    PHASES,
    MissionResult,
    VehicleResult,
    essential_summary,
)
from apf_mission.mission_setup import (
    NodeParameterError,
    check_command_files,
    check_config,
    check_node_parameters,
    mission_bag_path,
    scenario_file,
)
from apf_mission.mission_signals import Background, Interrupt
from apf_world.scenario import load_scenario

if TYPE_CHECKING:
    from apf_analysis.plot_worker import PlotWorkers

# What callers (apf_mission_cli, mission.launch.py, the tests and the bench) import from here.
__all__ = [
    'GRAPH_WAIT',
    'MCAP_MAGIC',
    'PHASES',
    'REPORT_FALLBACK',
    'Mission',
    'MissionConfig',
    'MissionConflictError',
    'MissionResult',
    'MissionSetup',
    'NodeParameterError',
    'VehicleResult',
    'bag_is_finalized',
    'check_bag_folder',
    'domain_lock',
    'essential_summary',
    'fallback_report_dir',
    'format_report',
    'graph_conflict',
    'mission_bag_path',
    'node_commands',
    'node_of',
    'report_dir_for',
    'run_mission',
    'scenario_file',
    'start_gate_spec',
    'validate',
    'write_report',
]

TICK = 0.02  # wall s between looks at the graph: the monitor never competes for the CPU


def validate(config: MissionConfig) -> MissionSetup:
    """Phase 1: check the configuration, the ROS domain, the scenario, the bag path, the
    files the nodes will read and the command lines, and have the nodes check the
    parameters given to them (:func:`check_node_parameters`).

    Raises :class:`apf_mission.mission_checks.MissionConfigError` for a configuration
    that cannot start (a number out of its range, a parameter the mission sets itself,
    a malformed ``ROS_DOMAIN_ID``, a vehicle or parameter file that is not a regular
    file, a control character in a command line, a bag name that cannot be a file),
    :class:`apf_world.scenario.ScenarioError` for an invalid scenario,
    :class:`apf_bag.bag_writer.BagError` when the bag's folder cannot take it and
    :class:`NodeParameterError` when a node refuses its parameters (nothing has started).
    """
    check_config(config)
    domain = ros_domain_id()
    if config.scenario_path is not None:
        bad = control_character(str(config.scenario_path))
        if bad:
            shown = printable(str(config.scenario_path))
            raise MissionConfigError(
                f'scenario {shown}: the file name has a control character ({bad})'
            )
    scenario = load_scenario(config.scenario_path)
    for index, spec in enumerate(scenario.vehicles if scenario.is_fleet else ()):
        for node, params in spec.parameters.items():
            check_owned(f'vehicles[{index}] ({spec.name}) parameters', node, params, None)
    scenario_path = scenario_file(config.scenario_path)
    bag = mission_bag_path(config, scenario)
    goal = [float(scenario.goal[0]), float(scenario.goal[1]), float(scenario.altitude)]
    commands = node_commands(config, scenario_path, bag, scenario)
    check_command_files(config, commands)
    check_node_parameters(config, commands, scenario)
    if config.record:  # last: it makes the bag's folder
        check_bag_folder(bag)
    return MissionSetup(
        config=config,
        scenario=scenario,
        scenario_path=scenario_path,
        bag=bag,
        report_dir=report_dir_for(bag),
        goal=goal,
        commands=commands,
        domain_id=domain,
    )


class Mission(ReportPhase):
    """One mission, phase by phase: :meth:`check_graph`, :meth:`launch`,
    :meth:`start_gate`, :meth:`fly`, :meth:`stop`, :meth:`report` (after :func:`validate`).

    :func:`run_mission` runs them in that order; each is a method a test can drive. The
    monitor node, its executor and the judge live from construction until :meth:`stop`.
    """

    def __init__(self, setup: MissionSetup, interrupt: Interrupt | None = None) -> None:
        self.setup = setup
        self.config = config = setup.config
        self.printer = Printer(config.out or sys.stdout, config.quiet)
        fleet = setup.scenario.vehicles if setup.scenario.is_fleet else ()
        criteria = config.criteria.in_gusts(setup.scenario.air.gusty)  # the monitors' rule
        # One watcher (and judge) per vehicle of a fleet, each in its vehicle's namespace;
        # the fleet's judge combines theirs (mission_core.fleet_verdict).
        judges = {
            spec.name: MissionJudge(
                [float(spec.goal[0]), float(spec.goal[1]), float(setup.scenario.altitude)],
                criteria,
                config.limits,
                external=True,
            )
            for spec in fleet
        }
        self.judge: MissionJudge | FleetJudge = (
            FleetJudge(judges)
            if fleet
            else MissionJudge(setup.goal, criteria, config.limits, external=True)
        )
        self.interrupt = interrupt or Interrupt()
        self.context = Context()
        # Every node a process, the simulator, the recorder and this one.
        use_discovery_profile(len(setup.commands) + 1)
        # The domain as validate parsed it, for this process and every node it starts (rcl
        # reads "7 " as 7: each reads the same number).
        self.domain = ros_domain_id() if setup.domain_id is None else setup.domain_id
        rclpy.init(
            args=[],
            context=self.context,
            domain_id=self.domain,
            signal_handler_options=SignalHandlerOptions.NO,
        )
        self.environment = {**os.environ, DOMAIN_VARIABLE: str(self.domain)}
        # name -> watcher ('' the one vehicle's); self.monitor is the first (on_tick's).
        self.monitors: dict[str, MissionMonitor] = {}
        for name, judge in judges.items() or [('', self.judge)]:
            self.monitors[name] = MissionMonitor(
                self.context,
                judge,
                on_text=self._vehicle_note(name),
                namespace=f'/{name}' if name else None,
                scenario=setup.scenario.for_vehicle(name),
            )
        self.monitor = next(iter(self.monitors.values()))
        self.executor = SingleThreadedExecutor(context=self.context)
        for monitor in self.monitors.values():
            self.executor.add_node(monitor.node)
        self.flight: list[NodeProcess] = []
        self.recorder: NodeProcess | None = None
        self.codes: dict[str, int] = {}
        self.started = time.monotonic()
        self.wall_time: float | None = None
        self.flight_rate: float | None = None
        self._exited: set[str] = set()
        self._closed = False
        self._lock: TextIO | None = None
        self._held: dict[str, NodeProcess] = {}  # started by check_graph, until launch
        # The stops of the flight nodes and of the recorder (stop), awaited by report.
        self._flight_stop: Background | None = None
        self._recorder_stop: Background | None = None
        self._plot_workers: PlotWorkers | None = None  # started by launch, used by report
        self.cpu_placement: dict[str, list[int]] = {}  # key -> CPUs (launch: cpu_placement)
        self._runner_cpus: set[int] | None = None  # the runner's own, while it is placed
        self._made_report_dir = False
        self._spin_failed = False  # a callback failed while stopping (said once)

    # -- phases ---------------------------------------------------------------------------
    def check_graph(self) -> None:
        """Phase 2a: refuse to start beside another mission (their topics would mix):
        :class:`MissionConflictError`, with the monitor shut down and nothing left
        behind. Two checks: this machine's lock for the ROS domain (held until the process
        ends, so two missions started at the same moment cannot both pass), then a look
        at the graph (a mission on another host, or nodes started by hand).

        The look takes ``graph_wait`` (two of the discovery profile's announcement
        periods) unless it sees such a node first; meanwhile the node processes start
        *held* (:data:`START_ORDER`): each imports what it needs and checks its command
        line, but joins the graph only when :meth:`launch` releases it, so their start-up
        runs during the look instead of after it. Refused, they are ended before they
        joined (:meth:`_discard_held`)."""
        if not self.config.check_graph:
            return
        try:
            self._lock = domain_lock(self.domain)
            self._start_held()
            conflict = graph_conflict(
                self.monitor.node,
                self.executor,
                self.config.graph_wait,
                vehicles=[name for name in self.monitors if name],
                domain=self.domain,
                until=lambda: all(
                    p.ready.is_set() or p.poll() is not None for p in self._held.values()
                ),
            )
        except BaseException:
            self._discard_held()
            self._close_ros()
            raise
        if conflict:
            self._discard_held()
            self._close_ros()
            raise MissionConflictError(conflict)

    def launch(self) -> None:
        """Phase 2b: start the recorder, the simulator, the planner, the controller and
        the mission monitor node all at once (or release them, when :meth:`check_graph`
        started them held). None waits for another: the simulator's start gate holds sim
        time at 0 until every one is subscribed to what it needs, the recorder to every
        flight topic."""
        setup, config = self.setup, self.config
        self.started = time.monotonic()
        if setup.scenario.is_fleet:
            where = 'vehicles ' + ', '.join(
                f'{v.name} ({v.start[0]:.2f}, {v.start[1]:.2f}) -> ({v.goal[0]:.2f}, '
                f'{v.goal[1]:.2f})'
                for v in setup.scenario.vehicles
            )
        else:
            where = f'goal ({setup.goal[0]:.2f}, {setup.goal[1]:.2f})'
        self.printer.note(
            f'apf_mission: scenario {setup.scenario.name} ({setup.scenario_path}), {where} '
            f'at {setup.goal[2]:.2f} m'
            + (f'; recording to {setup.bag}' if self.config.record else '; not recording')
        )
        if not self._held:
            self._held = {key: self._process(key) for key in self._start_keys()}
        plan = None
        if config.place_cpus:
            plan = placement(self._held, usable_cpus(), config.lockstep, setup.scenario.is_fleet)
        for key, proc in self._held.items():
            # Before the release: the threads its DDS participant starts inherit it.
            if plan is not None and place(proc.pid, plan[key]):
                self.cpu_placement[key] = sorted(plan[key])
            proc.release()
            self.printer.note(f'started {proc.name} (pid {proc.pid})')
            if key == 'recorder':
                self.recorder = proc
            else:
                self.flight.append(proc)
        self._held = {}
        if self.cpu_placement:
            names = {key: self.setup.commands[key].name for key in self.cpu_placement}
            placed = {key: set(cpus) for key, cpus in self.cpu_placement.items()}
            self.printer.note(describe(placed, names))
        if self.recorder is not None and config.analyze and config.plots:
            # It imports matplotlib during the start gate, then waits (no CPU) for the
            # flight to be over and the bag analysed.
            from apf_analysis.plot_worker import PlotWorkers

            self._plot_workers = PlotWorkers()
        if plan is not None:
            # The runner too, off the pair's CPU while it watches the flight (after its
            # plot process started, which stays where the scheduler puts it); stop() gives
            # it back every CPU it had for the analysis.
            self._runner_cpus = usable_cpus()
            place(os.getpid(), plan['planner'])

    def start_gate(self) -> None:
        """Phase 3: wait until sim time moves: the simulator's start gate has seen every
        node subscribed to what it needs (its log names what is missing) and the
        controller has answered t = 0. A flight that does not start within the start-up
        limit is a failed node."""
        if self.stopped():
            return
        started = self.wait_for(
            lambda: self.judge.sim_time is not None and self.judge.sim_time > 0.0,
            self.config.limits.startup,
            'the flight to start (the simulator holds t = 0 until its start gate opens)',
        )
        if not started and not self.stopped():
            self.judge.fail(
                Outcome.NODE_FAILED,
                f'the flight did not start within {self.config.limits.startup:g} s '
                "(the simulator's log names what its start gate waited for)",
            )

    def fly(self) -> None:
        """Phase 4: watch until there is a verdict (at the goal, crashed, a limit passed,
        a node died, or a signal)."""
        while True:
            self.tick()
            self.check_processes()
            if self.interrupt.signum is not None:
                self.judge.interrupt(f'stopped by {signal.Signals(self.interrupt.signum).name}')
            verdict = self.judge.verdict(self.monitor.wall())
            self.printer.progress(self.progress_line(), self.monitor.wall())
            if verdict is not None:
                return

    def stop(self) -> None:
        """Phase 5: SIGINT to the simulator, the controller, the planner and the monitor
        node at once (after the verdict the simulator holds its clock, so no lockstep
        traffic is running; each node takes the signal between two callbacks), then,
        once each has exited or left the graph (its node destroyed: it publishes no
        more), to the recorder, which finalizes the bag. The phase ends when the bag is
        finalized (or the recorder exited): the processes' own exits go on while
        :meth:`report` analyses the bag, which waits for their exit statuses before the
        verdict. Late messages are drained and the monitor shut down."""
        if self._closed:
            return
        self._discard_held()  # started by check_graph, never released (an interruption)
        if self._runner_cpus is not None:  # every CPU back, for the stop and the analysis
            place(os.getpid(), self._runner_cpus)
            self._runner_cpus = None
        monitor = self.monitor
        self.printer.progress(self.progress_line(), monitor.wall(), force=True)
        self.printer.end()
        self.wall_time = time.monotonic() - self.started
        # The flight's rate, before the shutdown drains late odometry into the meter.
        self.flight_rate = monitor.rate.factor
        grace = self.config.stop_grace
        sim = [p for p in self.flight if p.command is self.setup.commands['sim']]
        rest = [p for p in self.flight if p not in sim]
        self._flight_stop = Background(stop_processes, [*sim, *rest], grace=grace)
        if self.recorder is not None:
            # The recorder is stopped once no flight node can publish any more: each has
            # exited or left the graph (its node destroyed; what remains is the
            # interpreter's exit).
            node = self.monitor.node
            while not self._flight_stop.done():
                self._spin_stopping(TICK / 4)
                running = {
                    n for p in self.flight if p.poll() is None for n in p.command.node_names
                }
                if not running & graph_names(node):
                    break
            # It drains what it is behind by before it exits: a fleet's streams grow with
            # its size (16 vehicles' recorder, the busiest process, was still writing at
            # 20 s and was killed).
            vehicles = max(1, len(self.setup.scenario.vehicles))
            self._recorder_stop = Background(
                stop_processes, [self.recorder], grace=max(grace, 20.0 * max(1.0, vehicles / 4))
            )
            bag = self.setup.bag
            while not self._recorder_stop.done() and not bag_is_finalized(bag):
                self._spin_stopping(TICK / 4)
        else:
            self._stopped_processes()
        # Late messages (the last plan, events) still in the queue.
        for _ in range(20):
            self._spin_stopping(0.0)
        self._close_ros()

    def _spin_stopping(self, timeout: float) -> None:
        """One look at the graph while stopping: a callback's failure (a message it could
        not take) is said once and ends no more than that look, so the stop and the
        report go on."""
        try:
            self.executor.spin_once(timeout_sec=timeout)
        except Exception as err:
            if not self._spin_failed:
                self._spin_failed = True
                self.printer.note(
                    f'apf_mission: warning: a message could not be taken while stopping '
                    f'({type(err).__name__}: {err})'
                )

    # -- the loop's parts -----------------------------------------------------------------
    @property
    def processes(self) -> list[NodeProcess]:
        return [*self.flight, *([self.recorder] if self.recorder else [])]

    def tick(self) -> None:
        """One look at the graph: drain what arrived, call ``on_tick``, sleep out TICK."""
        tick_end = time.monotonic() + TICK
        # Drain what arrived (odometry keeps only the newest), and stop at the first look
        # that finds nothing: each look builds a wait set, about a millisecond of Python.
        monitors = self.monitors.values()
        for _ in range(8 * len(monitors)):
            before = sum(m.callbacks for m in monitors)
            self.executor.spin_once(timeout_sec=0.0)
            if sum(m.callbacks for m in monitors) == before:
                break
        for monitor in monitors:
            monitor.flush_goal()
        if self.config.on_tick is not None:
            self.config.on_tick(self.monitor, {p.name: p for p in self.processes})
        rest = tick_end - time.monotonic()
        if rest > 0:
            time.sleep(rest)

    def check_processes(self) -> None:
        """Tell the judge about every process that exited (once each), with the reason
        it printed."""
        for proc in self.processes:
            code = proc.poll()
            if code is not None and proc.name not in self._exited:
                self._exited.add(proc.name)
                proc.close_log()  # its last lines, to the end
                self.judge.on_process_exit(proc.name, code, proc.error_line())
                self.printer.note(
                    f'{proc.name} exited with status {code}; its log ends:\n' + proc.log_tail()
                )

    def stopped(self) -> bool:
        """A signal came or the judge has a verdict: the mission is over."""
        return (
            self.interrupt.signum is not None
            or self.judge.verdict(self.monitor.wall()) is not None
        )

    def runner_failed(self, err: BaseException) -> None:
        """The runner itself failed in a phase (a bug, the machine): the mission fails
        like a node, its traceback goes to ``logs/apf_mission.log`` in the report folder
        and the stop and the report follow as always."""
        log = self.setup.report_dir / 'logs' / f'{RUNNER_NODE}.log'
        kept = ''
        with contextlib.suppress(OSError):
            log.parent.mkdir(parents=True, exist_ok=True)
            log.write_text(''.join(traceback.format_exception(err)))
            kept = f'; its traceback is in {log}'
        self.judge.fail(
            Outcome.NODE_FAILED, f'{RUNNER_NODE} failed: {type(err).__name__}: {err}{kept}'
        )

    def wait_for(self, condition: Callable[[], bool], timeout: float, what: str) -> bool:
        """Tick until ``condition()``; False when it did not come (the mission was
        stopped, or ``timeout`` wall seconds passed: then say so and go on)."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if condition():
                return True
            self.tick()
            self.check_processes()
            if self.stopped():
                return False
        self.printer.note(f'apf_mission: warning: {what} not seen within {timeout:g} s; going on')
        return False

    def _start_keys(self) -> list[str]:
        """The commands in :data:`START_ORDER` (a fleet's vehicle by vehicle within each)."""
        keys = list(self.setup.commands)
        return sorted(keys, key=lambda key: START_ORDER.index(node_of(key)))

    def _vehicle_note(self, name: str) -> Callable[[str], None]:
        """A watcher's notes, a fleet's with the vehicle's name first."""
        if not name:
            return self.printer.note
        return lambda text: self.printer.note(f'{name}: {text}')

    def progress_line(self) -> str:
        """The progress line: the vehicle's, or the fleet's (how many reached, flying)."""
        judge = self.judge
        if not isinstance(judge, FleetJudge):
            return format_progress(self.monitor.progress())
        counts = judge.counts(self.monitor.wall())
        return format_fleet_progress(
            FleetProgress(
                sim_time=judge.sim_time,
                vehicles=len(judge.vehicles),
                reached=counts.get(Outcome.REACHED, 0),
                collided=counts.get(Outcome.COLLIDED, 0),
                timed_out=counts.get(Outcome.TIMEOUT, 0),
                real_time_factor=self.monitor.rate.factor,
            )
        )

    def _process(self, key: str, hold: bool = False) -> NodeProcess:
        cmd = self.setup.commands[key]
        log = self.setup.report_dir / 'logs' / f'{cmd.name}.log'
        return NodeProcess(cmd, log, env=self.environment, hold=hold)

    def _start_held(self) -> None:
        """Start every node process held (:meth:`check_graph`). The report folder, made
        for their logs, is removed again by :meth:`_discard_held` if it is new."""
        self._made_report_dir = not self.setup.report_dir.exists()
        for key in self._start_keys():
            self._held[key] = self._process(key, hold=True)

    def _discard_held(self) -> None:
        """End the held processes before they joined the graph, and remove their logs
        (and the report folder, when it was made for them)."""
        held, self._held = self._held, {}
        for proc in held.values():
            proc.discard()
        if held and self._made_report_dir:
            for folder in (self.setup.report_dir / 'logs', self.setup.report_dir):
                with contextlib.suppress(OSError):
                    folder.rmdir()

    def _close_ros(self) -> None:
        if not self._closed:
            self._closed = True
            self.executor.shutdown()
            for monitor in self.monitors.values():
                monitor.destroy()
            self.context.try_shutdown()
            if self._lock is not None:
                self._lock.close()  # releases the domain for the next mission
                self._lock = None


def run_mission(config: MissionConfig | None = None) -> MissionResult:
    """Fly one mission (see the module docstring) and return what happened.

    Raises :class:`apf_world.scenario.ScenarioError` for an invalid scenario (before any
    process starts), :class:`FileExistsError` when the bag already exists,
    :class:`NodeParameterError` when a node refuses its parameters,
    :class:`apf_bag.bag_writer.BagError` when the bag's folder cannot take it (unwritable,
    its disk full) and :class:`MissionConflictError` when another mission's nodes are on
    the graph (nothing started).
    """
    phases = PhaseClock()
    setup = validate(config or MissionConfig())
    phases.mark(PHASES[0])
    mission = Mission(setup)
    mission.check_graph()
    phases.mark(PHASES[1])
    with mission.interrupt:  # from here SIGINT and SIGTERM end the flight, not the process
        try:
            mission.launch()
            phases.mark(PHASES[2])
            mission.start_gate()
            phases.mark(PHASES[3])
            mission.fly()
            phases.mark(PHASES[4])
        except LaunchError as err:
            mission.judge.fail(Outcome.NODE_FAILED, str(err))
        except Exception as err:  # the runner's own failure: the nodes stopped, a report
            mission.runner_failed(err)
        finally:
            mission.stop()
            phases.mark(PHASES[5])
    result = mission.report()
    phases.mark(PHASES[6])
    result.phase_walls = phases.walls
    return result
