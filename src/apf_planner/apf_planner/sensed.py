"""One vehicle's planner flying on its scans, beyond the paper (``sensing: {mode: lidar}``;
no ROS): told nothing of the scenario's obstacles, it builds the map from each scan
(:mod:`apf_planner.mapping`), plans on it as on any occupancy map, checks the plan against
the map after each scan, and hands the scan's nearest returns to the reactive layer.

The sensing loop, once a scan period: the scan from where the vehicle is, the map
updated, then the rest of the current plan (from its point nearest the vehicle) measured
against the map's blocked cells: nearer than ``robot_radius`` to one is blocked, and the
caller replans at once (the lockstep: :mod:`quad_controller.lockstep`). A plan that
reached the goal stands until then; one that did not is made again at every replan
check, as is any among other vehicles. The planner is asked as any vehicle's planner is
(:class:`apf_planner.vehicle_planner.VehiclePlanner`, with the fleet's other vehicles,
which say where they are), on the map as built so far;
a plan that finds no way with the robot's radius is made again with the vehicle's (and 2
cm): the map's cells narrow a passage by up to a cell each side; with the unknown cells
planned occupied, one that still finds no way through the known free cells is made again
across the unknown ones; and last without the shadows of the surfaces seen (a gap seen
only in part is flown to and looked at). From a place where the map's cells come
nearer than ``robot_radius`` (they are squares: up to a cell nearer than the surfaces they
saw), a plan keeps the room the vehicle has rather than refusing to start.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Sequence
from dataclasses import replace
from typing import Any

import numpy as np

from apf_planner.mapping import LogOddsGrid, MappingSettings
from apf_planner.planner import PlanResult
from apf_planner.vehicle_planner import VehiclePlanner, published_waypoints
from apf_world.lidar import Scan, nearest_returns
from apf_world.occupancy import OccupancyMap
from apf_world.scenario import Obstacle, Scenario
from apf_world.sensing import told_world

ROOM_MARGIN = 0.02  # m: a plan from a tight place keeps this less than the room it has
NARROW_MARGIN = 0.02  # m beyond the vehicle's radius: the robot of a plan through a passage
# The worlds a plan is tried in (SensedPlanner.planning_scenario): the map with the robot's
# radius, then with the vehicle's and NARROW_MARGIN, then (unknown planned occupied) with
# the unknown cells free, then without the shadows of the surfaces: to go and look.
FULL, NARROW, OPTIMISTIC, BARE = 'full', 'narrow', 'optimistic', 'bare'
ATTEMPTS = (FULL, NARROW, OPTIMISTIC, BARE)

# (t, position (x, y, z), yaw) -> the scan taken there then.
ScanSource = Callable[[float, np.ndarray, float], Scan]


def remaining_plan(points: np.ndarray, position: np.ndarray) -> np.ndarray:
    """The plan's polyline (N, 2) from its point nearest ``position`` on."""
    if len(points) < 2:
        return points
    a, b = points[:-1], points[1:]
    e = b - a
    length = np.maximum(np.sum(e * e, axis=1), 1e-18)
    s = np.clip(np.sum((position - a) * e, axis=1) / length, 0.0, 1.0)
    nearest = a + s[:, None] * e
    k = int(np.argmin(np.linalg.norm(nearest - position, axis=1)))
    return np.vstack([nearest[k], points[k + 1 :]])


class SensedPlanner:
    """The planner of one vehicle of ``scenario`` (its own start and goal) that flies on
    the scans of ``scans`` every ``period`` s (None: the caller hands each scan to
    :meth:`observe`; see the module's docstring); the others as :class:`VehiclePlanner`'s."""

    def __init__(
        self,
        scenario: Scenario,
        scans: ScanSource | None,
        period: float,
        *,
        mapping: MappingSettings | None = None,
        vehicle_radius: float = 0.0,
        **planner: Any,
    ) -> None:
        self.told = told_world(scenario)
        self.scans = scans
        self.period = float(period)
        self.grid = LogOddsGrid(scenario.field_bounds, mapping, vehicle_radius)
        self.planner = VehiclePlanner(self.told, **planner)
        self.gain = scenario.planner.repulsive_gain
        self.current: np.ndarray | None = None  # the last plan's waypoints (N, 2)
        self.blocked = 0  # scans that found the plan blocked
        self.last_scan: Scan | None = None
        self._map: OccupancyMap | None = None
        self._map_version = -1
        self._checked_version = -1
        self._plan_radius = scenario.planner.robot_radius  # what the current plan keeps
        self._stands = False  # the current plan reached the goal

    @property
    def plans(self) -> int:
        return self.planner.plans

    def built_map(self) -> OccupancyMap:
        """The map as built so far, as the planner plans on it."""
        if self._map is None or self._map_version != self.grid.version:
            self._map, self._map_version = self.grid.occupancy(), self.grid.version
        return self._map

    def sense(self, t: float, state: Any) -> tuple[tuple[Obstacle, ...], bool]:
        """One turn of the sensing loop at ``t`` for the vehicle's ``state`` (position,
        ``euler``): the scan of ``scans``, then :meth:`observe`."""
        position = np.asarray(state.position, dtype=float)
        return self.observe(self.scans(t, position, float(state.euler[2])), position[:2])

    def observe(self, scan: Scan, position: np.ndarray) -> tuple[tuple[Obstacle, ...], bool]:
        """A scan taken with the vehicle at ``position`` (x, y): the map updated, then the
        scan's nearest returns (for the reactive layer) and whether the plan is blocked."""
        self.grid.update(scan)
        self.last_scan = scan
        blocked = self.plan_blocked(np.asarray(position, dtype=float)[:2])
        self.blocked += blocked
        self._stands = self._stands and not blocked
        return nearest_returns(scan, self.gain), blocked

    @property
    def stands(self) -> bool:
        """The current plan reached the goal and no scan has found it blocked since: it
        need not be made again (but among other vehicles)."""
        return self._stands

    def plan_blocked(self, position: np.ndarray) -> bool:
        """Whether the rest of the current plan passes nearer than ``robot_radius`` to a
        blocked cell of the map (measured when the map changed since the last check)."""
        if self.current is None or self.grid.version == self._checked_version:
            return False
        self._checked_version = self.grid.version
        rest = remaining_plan(self.current, position)
        if len(rest) < 2:
            return False
        radius = self._plan_radius
        grid = self.built_map()
        clearance = grid.segment_clearances(rest[:-1], rest[1:], cap=radius + grid.resolution)
        return bool(clearance.min() < radius) if radius > 0.0 else bool(clearance.min() <= 0.0)

    def planning_scenario(self, position: np.ndarray, attempt: str = FULL) -> Scenario:
        """The world a plan from ``position`` is made in, by ``attempt`` (:data:`ATTEMPTS`):
        the told world on the map as built; ``narrow``: the robot its own radius and
        ``NARROW_MARGIN``, for a passage the map's cells narrow (a cell is up to its
        diagonal nearer than the surface it saw); ``optimistic``: so, and the unknown
        cells free; ``bare``: so, and no cell in a surface's shadow blocked. Where
        the map's cells come nearer the vehicle than ``robot_radius``, the plan keeps what
        the vehicle has, down to its own radius less half a cell (what a cell's square adds
        to the surface it saw, on average), rather than refusing to start."""
        if attempt in (FULL, NARROW):
            grid = self.built_map()
        else:  # across the unknown cells; bare: their shadows too
            grid = self.grid.occupancy(unknown_is_free=True, shadow=attempt != BARE)
        told = replace(self.told, occupancy=grid)
        radius = told.planner.robot_radius
        if attempt != FULL:
            radius = min(radius, self.grid.vehicle_radius + NARROW_MARGIN)
        room = float(grid.clearance(position)[0]) - ROOM_MARGIN
        least = self.grid.vehicle_radius - 0.5 * grid.resolution
        radius = max(least, min(radius, room))
        if radius != told.planner.robot_radius:
            told = replace(told, planner=replace(told.planner, robot_radius=radius))
        return told

    def attempts(self) -> tuple[str, ...]:
        """The worlds a plan is tried in, in order, until one reaches the goal."""
        if self.grid.settings.unknown_is_free:
            return tuple(a for a in ATTEMPTS if a != OPTIMISTIC)
        return ATTEMPTS

    def took(self, result: PlanResult) -> np.ndarray:
        """``result`` is the current plan: its published waypoints (N, 2)."""
        points = published_waypoints(result)
        self.current = points if len(points) else None
        self._plan_radius = result.robot_radius_m
        self._stands = result.success
        self._checked_version = self.grid.version
        return points

    def waypoints(self, position: np.ndarray, obstacles: Iterable[Obstacle]) -> np.ndarray:
        """A plan from ``position`` on the map as built, around the fleet's other vehicles
        among ``obstacles`` (the rest, the scan's returns, are in the map): waypoints
        (N, 3) at the altitude, as :meth:`VehiclePlanner.waypoints`; none (N = 0) while
        the current plan stands (:attr:`stands`) and no other vehicle is about."""
        vehicles: Sequence[Obstacle] = tuple(o for o in obstacles if o.vehicle)
        if self._stands and not vehicles:
            return np.zeros((0, 3))  # the plan stands: no scan found it blocked
        position = np.asarray(position, dtype=float)
        for attempt in self.attempts():
            self.planner.scenario = self.planning_scenario(position, attempt)
            result = self.planner.plan(position, vehicles)
            if result.success:
                break
        points = self.took(result)
        return np.column_stack([points, np.full(len(points), self.told.altitude)])
