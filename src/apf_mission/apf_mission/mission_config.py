"""What a mission is asked to do (:class:`MissionConfig`), and what
:func:`apf_mission.mission.validate` settled from it before anything starts
(:class:`MissionSetup`)."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, TextIO

from apf_mission.mission_core import (
    GoalCriteria,
    Limits,
)
from apf_mission.mission_guard import GRAPH_WAIT
from apf_mission.mission_launch import (
    NodeCommand,
    NodeProcess,
)
from apf_mission.mission_monitor import MissionMonitor
from apf_world.flight_settings import MISSION_ODOMETRY_RATE
from apf_world.scenario import Scenario


@dataclass
class MissionConfig:
    """What to fly and how. ``scenario_path`` None: the paper's (embedded) scenario."""

    scenario_path: str | Path | None = None
    bag: str | Path | None = None  # None: bags/<scenario>_<date>_<time>.mcap
    bag_directory: str | Path = 'bags'
    record: bool = True
    analyze: bool = True
    plots: bool = True
    criteria: GoalCriteria = field(default_factory=GoalCriteria)
    limits: Limits = field(default_factory=Limits)
    real_time_factor: float = 0.0
    lockstep: bool = True
    # The lockstep period: the simulator's odometry rate and the controller's control rate
    # (one round trip sim -> controller -> sim per period). 50 Hz halves the messages of
    # the nodes' 100 Hz default, which bounds the mission's speed on a small machine,
    # and keeps the attitude loop (poles at 6 and 11.6 rad/s) far below Nyquist
    # (157 rad/s); docs/mission.md gives the figures.
    control_rate: float = MISSION_ODOMETRY_RATE
    vehicle_file: str = ''
    params_files: list[str] = field(default_factory=list)
    # extra parameters per node: {'planner'|'sim'|'controller': {name: value}}
    node_params: dict[str, dict[str, Any]] = field(default_factory=dict)
    stop_grace: float = 10.0
    check_graph: bool = True  # refuse to start beside another mission's nodes
    # The runner's own in-process monitor (node apf_mission) is in the start gate too, so
    # it sees the flight from t = 0; a launch file, which has no such node, sets False.
    watch_in_process: bool = True
    graph_wait: float = GRAPH_WAIT  # wall s of discovery before that look
    # The lockstep pair (simulator, controller) on one CPU, the other nodes on the rest
    # (apf_mission.cpu_placement); a single vehicle in lockstep on two CPUs or more only.
    place_cpus: bool = True
    out: TextIO | None = None  # progress and report; None: sys.stdout
    # Where report.json goes when the folder beside the bag cannot take it (a full disk);
    # None: <temporary folder>/apf_mission_reports.
    report_fallback: Path | None = None
    quiet: bool = False  # no progress lines (the report is still returned)
    # Called every tick with the monitor and the running processes by name (tests use it
    # to send a new goal or to kill a node mid-flight).
    on_tick: Callable[[MissionMonitor, dict[str, NodeProcess]], None] | None = None


@dataclass
class MissionSetup:
    """What :func:`validate` settled before anything starts: the scenario, the files, the
    goal and the four processes' command lines."""

    config: MissionConfig
    scenario: Scenario
    scenario_path: str
    bag: Path
    report_dir: Path
    goal: list[float]
    commands: dict[str, NodeCommand]
    # ROS_DOMAIN_ID as rcl reads it (mission_checks.ros_domain_id); None: read it again.
    domain_id: int | None = None
