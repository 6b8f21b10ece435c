"""Scenario files: the field, start and goal, obstacles and planner settings.

The format is the contract of docs/scenarios.md. Lengths are in metres.
Everything is validated where it is loaded, so that a bad scenario is refused before
anything plans or flies: :class:`ScenarioError` names the offending key.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field, replace
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from apf_common.limits import (  # what a scenario may ask for (docs/scenarios.md, 'Limits')
    MAX_BOUNDARY_POINTS,
    MAX_FIELD_SIDE,
    MAX_GAIN,
    MAX_ITERATIONS,
    MAX_NAME,
    MAX_OBSTACLE_SPEED,
    MAX_OBSTACLES,
    MAX_OUTSIDE,
    MAX_ROBOT_RADIUS,
    MAX_SCENARIO_NAME,
    MAX_VEHICLE_NAME,
    MAX_VEHICLES,
    MAX_VERTICES,
    MIN_FIELD_SIDE,
    MIN_LENGTH,
)
from apf_common.safe_yaml import excerpt, read_yaml_file
from apf_world.air import Air, parse_air
from apf_world.flight_settings import FlightSettings, check_gust_lag, parse_flight_settings
from apf_world.geometry import polygon_is_simple, polygon_signed_distance
from apf_world.odometry import OdometrySettings, parse_odometry
from apf_world.scenario_values import (
    ScenarioError,
    _mapping,
    _number,
    _plain_string,
    _vector,
)
from apf_world.sensing import Sensing, parse_sensing
from apf_world.walls import WALL_NAMES, wall_gaps
from quad_model.vehicle import DEFAULT_VEHICLE_RADIUS

# hybrid: the paper's verlet, and the navigation function where verlet is trapped;
# navigation: the navigation function alone (docs/planner.md).
PLANNER_METHODS = ('hybrid', 'verlet', 'plain', 'navigation')


# DEFAULT_VEHICLE_RADIUS (quad_model's, Table II's vehicle as a sphere): the size another
# vehicle has in a vehicle's world until the simulator says otherwise, and the vehicle a
# start must fit and planner.vehicle_margin is over.
# A vehicle's name is its namespace: one ROS name token, plain (a letter, then letters,
# digits and single underscores between them: rcl refuses a leading digit, '__' is ROS's
# own (__ns, __node), a leading '_' hides topics, a trailing one reads as a typo of them).
VEHICLE_NAME = re.compile(rf'(?=.{{1,{MAX_VEHICLE_NAME}}}$)[A-Za-z](?:_?[A-Za-z0-9])*')
# The scenario's name becomes part of file names (the bag's): plain, never hidden, never
# taken for an option.
SCENARIO_NAME = re.compile(rf'(?=.{{1,{MAX_SCENARIO_NAME}}}$)[A-Za-z0-9_][A-Za-z0-9_.-]*')
# The nodes of a vehicle that a scenario may give parameters to.
VEHICLE_NODES = ('planner', 'controller', 'monitor')


@dataclass(frozen=True)
class Obstacle:
    """One obstacle: a circle (``radius`` set) or a polygon (``vertices`` set).

    ``repulsive_gain`` is the paper's RFC for this obstacle; ``velocity`` (m/s) is zero for
    a static obstacle. ``vehicle``: another vehicle of a fleet, seen as an obstacle
    (:meth:`Scenario.for_vehicle`); it counts as moving even while it hovers.
    """

    name: str
    repulsive_gain: float
    center: np.ndarray | None = None
    radius: float | None = None
    vertices: np.ndarray | None = None
    velocity: np.ndarray = field(default_factory=lambda: np.zeros(2))
    vehicle: bool = False

    @property
    def is_circle(self) -> bool:
        return self.radius is not None

    @property
    def is_moving(self) -> bool:
        # What np.any(velocity != 0) says (NaN moves, -0.0 does not), without an array.
        return self.vehicle or bool(np.count_nonzero(self.velocity))

    def centroid(self) -> np.ndarray:
        return self.center if self.is_circle else self.vertices.mean(axis=0)

    def translated(self, offset: np.ndarray) -> Obstacle:
        """The same obstacle moved by ``offset`` (m)."""
        if self.is_circle:
            return replace(self, center=self.center + offset)
        return replace(self, vertices=self.vertices + offset)

    def signed_distance(self, points: np.ndarray) -> np.ndarray:
        """Signed distance (m) from each of ``points`` (N, 2) to the boundary; < 0 inside."""
        points = np.atleast_2d(points)
        if self.is_circle:
            return np.linalg.norm(points - self.center, axis=1) - self.radius
        return polygon_signed_distance(self.vertices, points)


@dataclass(frozen=True)
class PlannerSettings:
    """Planner settings of the scenario; defaults are the paper's Table I."""

    attractive_gain: float = 0.8  # AFC
    repulsive_gain: float = 1.0  # default RFC for obstacles that give none
    influence_distance: float = 0.5  # threshold distance to realize the impact
    point_spacing: float = 0.2  # spacing of the equidistant points
    method: str = 'hybrid'
    # Not in the paper (documented in docs/planner.md):
    attractive_threshold: float = 1.0  # d_t: attraction quadratic inside, bounded beyond, m
    step_size: float = 0.05  # length of one path step, m
    goal_tolerance: float = 0.1  # the goal is reached within this distance, m
    max_iterations: int = 4000  # bound on path steps
    # The robot's radius, m: distances in the field are from its surface, and a path must
    # keep more than this from every obstacle and wall (0: the paper's point robot).
    robot_radius: float = 0.0
    # The navigation function behind the heuristic (methods hybrid and navigation):
    grid_resolution: float = 0.1  # m: its first grid's cell size
    min_grid_resolution: float = 0.0005  # m: the finest grid around narrow passages
    repulsion_weight: float = 0.25  # weight of the paper's U_rep in the cost of a move
    clearance_margin: float = 0.05  # m: shortened paths keep robot_radius + this where they can
    corner_radius: float = 0.3  # m: corners are rounded from this far before them


@dataclass(frozen=True)
class VehicleSpec:
    """One vehicle of a scenario: its ``name`` (its namespace; '' for the single-vehicle
    form), start and goal [x, y] (m), its vehicle parameter file (absolute; None: the
    mission's) and ``parameters`` for its nodes (node key -> {parameter: value})."""

    name: str
    start: np.ndarray
    goal: np.ndarray
    vehicle_file: str | None = None
    parameters: dict[str, dict[str, Any]] = field(default_factory=dict)

    @property
    def namespace(self) -> str:
        return f'/{self.name}' if self.name else '/'


@dataclass(frozen=True)
class Scenario:
    """A validated scenario. ``start`` and ``goal`` are the first vehicle's; a fleet
    (``is_fleet``: the file has ``vehicles:``) lists every vehicle in ``fleet``."""

    name: str
    field_size: np.ndarray  # [length x, width y]
    start: np.ndarray
    goal: np.ndarray
    altitude: float
    obstacles: tuple[Obstacle, ...]
    planner: PlannerSettings
    fleet: tuple[VehicleSpec, ...] = ()
    is_fleet: bool = False
    # The field's south-west corner: the field is [x0, x0 + Lx] x [y0, y0 + Ly] (a map's
    # origin; [0, 0] for a field given by its size).
    field_origin: np.ndarray = field(default_factory=lambda: np.zeros(2))
    # The occupancy map the world is made of (an apf_world.occupancy.OccupancyMap), or
    # None: blocked cells are solid like obstacles (docs/maps.md).
    occupancy: Any = None
    air: Air = field(default_factory=Air)  # the simulator's aerodynamics and wind (apf_world.air)
    # How the controller flies it (apf_world.flight_settings): the disturbance rejection.
    controller: FlightSettings = field(default_factory=FlightSettings)
    sensing: Sensing = field(default_factory=Sensing)  # what the vehicle knows (apf_world.sensing)
    # What the controllers see of the state (apf_world.odometry; default: the exact state).
    odometry: OdometrySettings = field(default_factory=OdometrySettings)

    @property
    def field_bounds(self) -> tuple[float, float, float, float]:
        """(x0, y0, x1, y1): the field's south-west and north-east corners (m)."""
        x0, y0 = (float(v) for v in self.field_origin)
        return x0, y0, x0 + float(self.field_size[0]), y0 + float(self.field_size[1])

    @property
    def vehicles(self) -> tuple[VehicleSpec, ...]:
        """Every vehicle, never empty: the single-vehicle form is one unnamed vehicle."""
        return self.fleet or (VehicleSpec('', self.start, self.goal),)

    def vehicle(self, name: str) -> VehicleSpec:
        for spec in self.vehicles:
            if spec.name == name:
                return spec
        names = ', '.join(v.name or "''" for v in self.vehicles)
        raise ScenarioError(f'vehicles: no vehicle named {name!r} (the scenario has {names})')

    def for_vehicle(self, name: str, vehicle_radius: float = DEFAULT_VEHICLE_RADIUS) -> Scenario:
        """The world as vehicle ``name`` sees it: its own start and goal, and every other
        vehicle as a circle obstacle of ``vehicle_radius`` at its start (after the
        scenario's obstacles, in fleet order, named by the vehicle: the simulator's
        ``<name>/world/obstacles`` markers move them)."""
        own = self.vehicle(name)
        if not self.is_fleet:
            return self
        others = tuple(
            Obstacle(
                v.name,
                self.planner.repulsive_gain,
                center=np.array(v.start, dtype=float),
                radius=float(vehicle_radius),
                vehicle=True,
            )
            for v in self.fleet
            if v.name != name
        )
        return replace(
            self,
            start=own.start,
            goal=own.goal,
            obstacles=self.obstacles + others,
            fleet=(own,),
        )

    def with_goal(self, goal: np.ndarray) -> Scenario:
        goal = np.asarray(goal, dtype=float)
        fleet = self.fleet
        if len(fleet) == 1:
            fleet = (replace(fleet[0], goal=goal),)
        return replace(self, goal=goal, fleet=fleet)

    def with_start(self, start: np.ndarray) -> Scenario:
        start = np.asarray(start, dtype=float)
        fleet = self.fleet
        if len(fleet) == 1:
            fleet = (replace(fleet[0], start=start),)
        return replace(self, start=start, fleet=fleet)

    def with_obstacles(self, obstacles: tuple[Obstacle, ...]) -> Scenario:
        return replace(self, obstacles=tuple(obstacles))

    def with_map(self, occupancy: Any) -> Scenario:
        """The scenario with ``occupancy`` as its map and the map's extent as its field (as
        a scenario's ``map:`` gives them); start, goal and obstacles as they are. Raises
        ScenarioError when the map's extent is not a field (:func:`map_field`)."""
        size, origin = map_field(occupancy)
        return replace(self, field_size=size, field_origin=origin, occupancy=occupancy)


_TOP_KEYS = {
    'name', 'field', 'map', 'unknown', 'start', 'goal', 'altitude', 'obstacles', 'planner',
    'vehicles', 'aerodynamics', 'wind', 'sensing', 'odometry', 'controller',
}  # fmt: skip
UNKNOWN_CELLS = ('occupied', 'free')  # what a map's unknown cells are (``unknown:``)
_VEHICLE_KEYS = {'name', 'start', 'goal', 'vehicle_file', 'parameters'}
_OBSTACLE_KEYS = {'name', 'circle', 'polygon', 'repulsive_gain', 'velocity'}
# planner.vehicle_margin: the robot is the vehicle's sphere plus this (robot_radius is then
# DEFAULT_VEHICLE_RADIUS + vehicle_margin; a scenario gives one of the two).
VEHICLE_MARGIN = 'vehicle_margin'
_PLANNER_KEYS = {*PlannerSettings.__dataclass_fields__, VEHICLE_MARGIN}
# The numeric planner keys and their limits (docs/scenarios.md, 'Limits').
_LENGTH = {'positive': True, 'low': MIN_LENGTH, 'high': MAX_FIELD_SIDE, 'unit': 'm'}
_GAIN = {'non_negative': True, 'high': MAX_GAIN}
_MARGIN = {'non_negative': True, 'high': MAX_FIELD_SIDE, 'unit': 'm'}
_PLANNER_LIMITS: dict[str, dict[str, Any]] = {
    'attractive_gain': _GAIN,
    'repulsive_gain': _GAIN,
    'repulsion_weight': _GAIN,
    'influence_distance': _LENGTH,
    'point_spacing': _LENGTH,
    'attractive_threshold': _LENGTH,
    'step_size': _LENGTH,
    'goal_tolerance': _LENGTH,
    'grid_resolution': _LENGTH,
    'min_grid_resolution': _LENGTH,
    'robot_radius': {'non_negative': True, 'high': MAX_ROBOT_RADIUS, 'unit': 'm'},
    # The robot it makes stays within MAX_ROBOT_RADIUS.
    VEHICLE_MARGIN: {
        'non_negative': True,
        'high': MAX_ROBOT_RADIUS - DEFAULT_VEHICLE_RADIUS,
        'unit': 'm',
    },
    'clearance_margin': _MARGIN,
    'corner_radius': _MARGIN,
}


# An obstacle's coordinates: within MAX_OUTSIDE of the field's largest extent.
_COORDINATE = {'low': -MAX_OUTSIDE, 'high': MAX_FIELD_SIDE + MAX_OUTSIDE, 'unit': 'm'}
_SPEED = {'low': -MAX_OBSTACLE_SPEED, 'high': MAX_OBSTACLE_SPEED, 'unit': 'm/s'}


def _parse_obstacle(raw: Any, index: int, default_gain: float) -> Obstacle:
    key = f'obstacles[{index}]'
    raw = _mapping(raw, key, _OBSTACLE_KEYS)
    name = _plain_string(raw.get('name', f'obstacle_{index}'), f'{key}.name')
    if len(name) > MAX_NAME:
        raise ScenarioError(f'{key}.name: {len(name)} characters, more than {MAX_NAME}')
    gain = default_gain
    if 'repulsive_gain' in raw:
        gain = _number(
            raw['repulsive_gain'], f'{key}.repulsive_gain', non_negative=True, high=MAX_GAIN
        )
    velocity = np.zeros(2)
    if 'velocity' in raw:
        velocity = _vector(raw['velocity'], f'{key}.velocity', **_SPEED)
        speed = float(np.hypot(*velocity))
        if speed > MAX_OBSTACLE_SPEED:
            raise ScenarioError(
                f'{key}.velocity: {speed:g} m/s is above the limit {MAX_OBSTACLE_SPEED:g} m/s'
            )
    has_circle, has_polygon = 'circle' in raw, 'polygon' in raw
    if has_circle == has_polygon:
        raise ScenarioError(f'{key}: give exactly one of circle or polygon')
    if has_circle:
        circle = _mapping(raw['circle'], f'{key}.circle', {'center', 'radius'})
        for sub in ('center', 'radius'):
            if sub not in circle:
                raise ScenarioError(f'{key}.circle.{sub}: missing')
        center = _vector(circle['center'], f'{key}.circle.center', **_COORDINATE)
        radius = _number(
            circle['radius'], f'{key}.circle.radius', positive=True, high=MAX_FIELD_SIDE,
            unit='m',
        )  # fmt: skip
        return Obstacle(name, gain, center=center, radius=radius, velocity=velocity)
    polygon = raw['polygon']
    if not isinstance(polygon, list) or len(polygon) < 3:
        raise ScenarioError(f'{key}.polygon: needs at least 3 vertices [[x, y], ...]')
    if len(polygon) > MAX_VERTICES:
        raise ScenarioError(f'{key}.polygon: {len(polygon)} vertices, more than {MAX_VERTICES}')
    vertices = np.array(
        [_vector(v, f'{key}.polygon[{i}]', **_COORDINATE) for i, v in enumerate(polygon)]
    )
    if not polygon_is_simple(vertices):
        raise ScenarioError(f'{key}.polygon: intersects itself (or has zero area)')
    return Obstacle(name, gain, vertices=vertices, velocity=velocity)


def check_robot_fits(
    key: str,
    point: np.ndarray,
    size: np.ndarray,
    obstacles: tuple[Obstacle, ...],
    robot_radius: float,
    what: str = 'planner.robot_radius',
    origin: Any = (0.0, 0.0),
    occupancy: Any = None,
) -> None:
    """Refuse a ``point`` (the ``key`` start or goal) closer than ``robot_radius`` (named
    ``what`` in the message) to an obstacle, a wall of the field at ``origin`` or a blocked
    cell of ``occupancy`` (no check for the point robot, ``robot_radius`` 0). Other
    vehicles are not checked: they move on (the fleet's own starts and goals are kept
    apart)."""
    if robot_radius <= 0.0:
        return
    point = np.asarray(point, dtype=float)
    for i, obstacle in enumerate(obstacles):
        if obstacle.vehicle:
            continue
        d = float(obstacle.signed_distance(point)[0])
        if d <= robot_radius:
            raise ScenarioError(
                f'{key}: {point.tolist()} is {d:.3f} m from obstacles[{i}] ({obstacle.name}), '
                f'not more than {what} {robot_radius:g} m'
            )
    gaps = wall_gaps(point[0], point[1], size, origin)
    for wall, d in zip(WALL_NAMES, gaps, strict=True):
        if d <= robot_radius:
            raise ScenarioError(
                f'{key}: {point.tolist()} is {d:.3f} m from {wall}, '
                f'not more than {what} {robot_radius:g} m'
            )
    if occupancy is not None:
        d = float(occupancy.clearance(point)[0])
        if d <= robot_radius:
            raise ScenarioError(
                f'{key}: {point.tolist()} is {d:.3f} m from a blocked cell of the map, '
                f'not more than {what} {robot_radius:g} m'
            )


def _check_points(size: np.ndarray, obstacles: tuple[Obstacle, ...], spacing: float) -> None:
    """Refuse a field whose equidistant boundary points (section II) would be too many."""
    perimeter = 2.0 * float(size[0] + size[1])
    for o in obstacles:
        if o.is_circle:
            perimeter += 2.0 * math.pi * o.radius
        else:
            perimeter += float(
                np.linalg.norm(np.diff(o.vertices, axis=0, append=o.vertices[:1]), axis=1).sum()
            )
    points = perimeter / spacing
    if points > MAX_BOUNDARY_POINTS:
        raise ScenarioError(
            f'planner.point_spacing: {spacing:g} m gives {points:.3g} boundary points on the '
            f'walls and obstacles, more than {MAX_BOUNDARY_POINTS:g}'
        )


@dataclass(frozen=True)
class _Room:
    """What a start or goal is checked against: the field, its static obstacles, the map."""

    size: np.ndarray
    origin: np.ndarray
    obstacles: tuple[Obstacle, ...]
    occupancy: Any = None


def _check_point(key: str, value: Any, room: _Room, robot_radius: float) -> np.ndarray:
    """A start or goal ``value`` as [x, y], refused outside the field, inside an obstacle
    or a cell of the map that is not free, or within ``robot_radius`` of one or of a wall;
    a start also where the vehicle of Table II (``DEFAULT_VEHICLE_RADIUS``) would touch
    one, which the simulator refuses (a goal there is the point robot's to plan to, and a
    flight's to be judged on)."""
    point = _vector(value, key)
    low, high = room.origin, room.origin + room.size
    if np.any(point <= low) or np.any(point >= high):
        raise ScenarioError(
            f'{key}: {point.tolist()} is outside the field [{low[0]:g}, {high[0]:g}] x '
            f'[{low[1]:g}, {high[1]:g}]'
        )
    for i, obstacle in enumerate(room.obstacles):
        if obstacle.signed_distance(point)[0] <= 0.0:
            raise ScenarioError(
                f'{key}: {point.tolist()} is inside obstacles[{i}] ({obstacle.name})'
            )
    if room.occupancy is not None and not room.occupancy.is_free(point[0], point[1]):
        column, row = room.occupancy.cell_of(point[0], point[1])
        what = 'unknown' if room.occupancy.cells[row, column] < 0 else 'occupied'
        raise ScenarioError(
            f'{key}: {point.tolist()} is in an {what} cell of the map (column {column}, '
            f'row {row} from the bottom)'
        )
    fits = (room.size, room.obstacles)
    where = {'origin': room.origin, 'occupancy': room.occupancy}
    if key.endswith('start') and robot_radius < DEFAULT_VEHICLE_RADIUS:
        check_robot_fits(key, point, *fits, DEFAULT_VEHICLE_RADIUS, 'the vehicle radius', **where)
    check_robot_fits(key, point, *fits, robot_radius, **where)
    return point


def _parameters(raw: Any, key: str) -> dict[str, dict[str, Any]]:
    """A vehicle's ``parameters``: node key -> {parameter: scalar or list of scalars}; the
    nodes check the names and values themselves before anything flies."""
    raw = _mapping(raw or {}, key, set(VEHICLE_NODES))
    out: dict[str, dict[str, Any]] = {}
    for node, params in raw.items():
        params = params or {}
        if not isinstance(params, dict):
            raise ScenarioError(f'{key}.{node}: expected a mapping, got {excerpt(params)}')
        for name, value in params.items():
            items = value if isinstance(value, list) else [value]
            if not isinstance(name, str) or not name:
                raise ScenarioError(f'{key}.{node}: a parameter name must be a string')
            _plain_string(name, f'{key}.{node}')
            if not all(isinstance(v, bool | int | float | str) for v in items):
                raise ScenarioError(
                    f'{key}.{node}.{name}: expected a number, string, boolean or a list of '
                    f'them, got {excerpt(value)}'
                )
            for v in items:
                if isinstance(v, str) and v:
                    _plain_string(v, f'{key}.{node}.{name}')
        out[node] = dict(params)
    return out


def _parse_vehicles(
    raw: Any, room: _Room, planner: PlannerSettings, base_dir: Path | None
) -> tuple[VehicleSpec, ...]:
    """The ``vehicles:`` list: names that are namespaces, each start and goal checked as
    the single vehicle's are, and no two starts (or two goals) where two vehicles cannot be
    at once: within ``2 * max(robot_radius, DEFAULT_VEHICLE_RADIUS)`` of each other."""
    if not isinstance(raw, list) or not raw:
        raise ScenarioError(f'vehicles: expected a non-empty list, got {excerpt(raw)}')
    if len(raw) > MAX_VEHICLES:
        raise ScenarioError(f'vehicles: {len(raw)} vehicles, more than {MAX_VEHICLES}')
    specs: list[VehicleSpec] = []
    for index, entry in enumerate(raw):
        key = f'vehicles[{index}]'
        entry = _mapping(entry, key, _VEHICLE_KEYS)
        for required in ('name', 'start', 'goal'):
            if required not in entry:
                raise ScenarioError(f'{key}.{required}: missing')
        name = entry['name']
        if not isinstance(name, str) or not VEHICLE_NAME.fullmatch(name):
            raise ScenarioError(
                f'{key}.name: {excerpt(name)} is not a namespace name (a letter, then letters, '
                f'digits and single _ between them, {MAX_VEHICLE_NAME} characters at most)'
            )
        if any(s.name == name for s in specs):
            raise ScenarioError(f'vehicles: duplicate name {name!r}')
        if any(o.name == name for o in room.obstacles):
            # In a vehicle's world the others are obstacles named by the vehicle.
            raise ScenarioError(f'{key}.name: {name!r} is also the name of an obstacle')
        start = _check_point(f'{key}.start', entry['start'], room, planner.robot_radius)
        goal = _check_point(f'{key}.goal', entry['goal'], room, planner.robot_radius)
        vehicle_file = entry.get('vehicle_file')
        if vehicle_file is not None:
            _plain_string(vehicle_file, f'{key}.vehicle_file', 'a file name')
            path = Path(vehicle_file)
            if not path.is_absolute() and base_dir is not None:
                path = base_dir / path
            vehicle_file = str(path)
        parameters = _parameters(entry.get('parameters'), f'{key}.parameters')
        specs.append(VehicleSpec(name, start, goal, vehicle_file, parameters))
    separation = 2.0 * max(planner.robot_radius, DEFAULT_VEHICLE_RADIUS)
    for which in ('start', 'goal'):
        for j, b in enumerate(specs):
            for i, a in enumerate(specs[:j]):
                d = float(np.linalg.norm(getattr(a, which) - getattr(b, which)))
                if d <= separation:
                    raise ScenarioError(
                        f'vehicles[{j}].{which}: {d:.3f} m from vehicles[{i}].{which} '
                        f'({a.name}); two vehicles need more than {separation:g} m '
                        '(2 * max(planner.robot_radius, the vehicle radius))'
                    )
    return tuple(specs)


def _parse_field(raw: dict, base_dir: Path | None) -> tuple[np.ndarray, np.ndarray, Any]:
    """(size, origin, occupancy map or None) of the scenario's ``field:`` or ``map:``."""
    if 'map' in raw:
        if 'field' in raw:
            raise ScenarioError('field: give either field or map (the map is the field), not both')
        return _parse_map(raw['map'], raw.get('unknown', 'occupied'), base_dir)
    if 'unknown' in raw:
        raise ScenarioError('unknown: only a scenario with a map has unknown cells')
    if 'field' not in raw:
        raise ScenarioError('field: missing (give field.size or a map)')
    field_raw = _mapping(raw['field'], 'field', {'size'})
    if 'size' not in field_raw:
        raise ScenarioError('field.size: missing')
    size = _vector(
        field_raw['size'], 'field.size', positive=True, low=MIN_FIELD_SIDE, high=MAX_FIELD_SIDE,
        unit='m',
    )  # fmt: skip
    return size, np.zeros(2), None


def _parse_map(value: Any, unknown: Any, base_dir: Path | None) -> tuple:
    """The ``map:`` file (a map_server YAML, relative to the scenario's folder) read with
    ``unknown:`` cells free or occupied: (size, origin, the map)."""
    from apf_world.occupancy import MapError, load_map  # it measures with apf_world.clearance

    _plain_string(value, 'map', 'a map_server YAML file name')
    if unknown not in UNKNOWN_CELLS:
        raise ScenarioError(f'unknown: expected occupied or free, got {excerpt(unknown)}')
    path = Path(value)
    if not path.is_absolute() and base_dir is not None:
        path = base_dir / path
    try:
        occupancy = load_map(path, unknown_is_free=unknown == 'free')
    except MapError as err:
        raise ScenarioError(f'map: {err}') from None
    return (*map_field(occupancy), occupancy)


def map_field(occupancy: Any) -> tuple[np.ndarray, np.ndarray]:
    """(size, origin) of the field an occupancy map is: its extent; raises ScenarioError
    (starting ``map:``) when a side is outside the field limits."""
    size = np.array([occupancy.width, occupancy.height], dtype=float) * occupancy.resolution
    for axis, side in zip('xy', size, strict=True):
        if not MIN_FIELD_SIDE <= side <= MAX_FIELD_SIDE:
            raise ScenarioError(
                f'map: {side:g} m along {axis}, outside the field limits '
                f'[{MIN_FIELD_SIDE:g}, {MAX_FIELD_SIDE:g}] m'
            )
    return size, np.asarray(occupancy.origin, dtype=float)


def parse_scenario(raw: Any, base_dir: Path | None = None) -> Scenario:
    """Validate a scenario mapping (as loaded from YAML) and build a :class:`Scenario`;
    relative ``vehicle_file`` names are taken from ``base_dir`` (the file's folder)."""
    raw = _mapping(raw, '', _TOP_KEYS)
    _check_ends_given(raw)
    name = _parse_name(raw.get('name', 'scenario'))
    size, origin, occupancy = _parse_field(raw, base_dir)
    planner = _parse_planner(raw.get('planner', {}) or {})
    altitude = _parse_altitude(raw.get('altitude', 1.0))
    obstacles = _parse_obstacles(raw.get('obstacles', []) or [], planner.repulsive_gain)
    _check_points(size, obstacles, planner.point_spacing)
    room = _Room(size, origin, obstacles, occupancy)
    names = [o.name for o in obstacles]
    duplicated = sorted({n for n in names if names.count(n) > 1})
    if duplicated:
        raise ScenarioError(f'obstacles: duplicate name {duplicated[0]!r}')
    fleet: tuple[VehicleSpec, ...] = ()
    if 'vehicles' in raw:
        fleet = _parse_vehicles(raw['vehicles'], room, planner, base_dir)
        start, goal = fleet[0].start, fleet[0].goal
    else:
        start = _check_point('start', raw['start'], room, planner.robot_radius)
        goal = _check_point('goal', raw['goal'], room, planner.robot_radius)
    controller, odometry = parse_flight_settings(raw), parse_odometry(raw)
    check_gust_lag(controller, odometry)
    return Scenario(
        name=name,
        field_size=size,
        start=start,
        goal=goal,
        altitude=altitude,
        obstacles=obstacles,
        planner=planner,
        fleet=fleet,
        is_fleet=bool(fleet),
        field_origin=origin,
        occupancy=occupancy,
        air=parse_air(raw),
        controller=controller,
        sensing=parse_sensing(raw),
        odometry=odometry,
    )


def _check_ends_given(raw: dict) -> None:
    """One vehicle's ``start`` and ``goal``, or a fleet's ``vehicles``: one of the two."""
    if 'vehicles' in raw:
        for single in ('start', 'goal'):
            if single in raw:
                raise ScenarioError(
                    f'{single}: give either start and goal (one vehicle) or vehicles, not both'
                )
    else:
        for required in ('start', 'goal'):
            if required not in raw:
                raise ScenarioError(f'{required}: missing')


def _parse_name(value: Any) -> str:
    name = _plain_string(value, 'name')
    if not SCENARIO_NAME.fullmatch(name):
        raise ScenarioError(
            f'name: {excerpt(name)} is not a plain name (up to {MAX_SCENARIO_NAME} letters, '
            'digits, _, - or ., not starting with . or -): it names the bag file'
        )
    return name


def _parse_planner(value: Any) -> PlannerSettings:
    """``planner:``, each key checked against its range."""
    planner_raw = _mapping(value, 'planner', _PLANNER_KEYS)
    planner_values: dict[str, Any] = {}
    for key, value in planner_raw.items():
        if key == 'method':
            if value not in PLANNER_METHODS:
                raise ScenarioError(
                    f'planner.method: expected one of {", ".join(PLANNER_METHODS)}, '
                    f'got {excerpt(value)}'
                )
            planner_values[key] = value
        elif key == 'max_iterations':
            if (
                isinstance(value, bool)
                or not isinstance(value, int)
                or not 1 <= value <= MAX_ITERATIONS
            ):
                raise ScenarioError(
                    f'planner.max_iterations: expected an integer in [1, {MAX_ITERATIONS}], '
                    f'got {excerpt(value)}'
                )
            planner_values[key] = value
        else:
            planner_values[key] = _number(value, f'planner.{key}', **_PLANNER_LIMITS[key])
    if VEHICLE_MARGIN in planner_values:
        if 'robot_radius' in planner_values:
            raise ScenarioError(
                f'planner.{VEHICLE_MARGIN}: give it or planner.robot_radius, not both'
            )
        margin = planner_values.pop(VEHICLE_MARGIN)
        planner_values['robot_radius'] = DEFAULT_VEHICLE_RADIUS + margin
    planner = PlannerSettings(**planner_values)
    if planner.min_grid_resolution > planner.grid_resolution:
        raise ScenarioError(
            f'planner.min_grid_resolution: {planner.min_grid_resolution:g} m is coarser than '
            f'planner.grid_resolution {planner.grid_resolution:g} m'
        )
    return planner


def _parse_altitude(value: Any) -> float:
    altitude = _number(value, 'altitude', positive=True, high=MAX_FIELD_SIDE)
    if altitude <= DEFAULT_VEHICLE_RADIUS:
        raise ScenarioError(
            f'altitude: {altitude:g} m: the vehicle (radius {DEFAULT_VEHICLE_RADIUS:g} m) would '
            'touch the ground'
        )
    return altitude


def _parse_obstacles(value: Any, repulsive_gain: float) -> tuple[Obstacle, ...]:
    """``obstacles:``, each with the default RFC ``repulsive_gain`` unless it gives one."""
    if not isinstance(value, list):
        raise ScenarioError(f'obstacles: expected a list, got {excerpt(value)}')
    if len(value) > MAX_OBSTACLES:
        raise ScenarioError(f'obstacles: {len(value)} obstacles, more than {MAX_OBSTACLES}')
    return tuple(_parse_obstacle(o, i, repulsive_gain) for i, o in enumerate(value))


def vehicle_for_namespace(scenario: Scenario, namespace: str) -> str:
    """The name of the vehicle whose nodes run in ``namespace`` ('/uav1' -> 'uav1'): ''
    for a single-vehicle scenario, whatever the namespace (one vehicle may be moved
    anywhere); a fleet's nodes must run in one of its vehicles' namespaces."""
    if not scenario.is_fleet:
        return ''
    name = namespace.strip('/')
    if any(v.name == name for v in scenario.fleet):
        return name
    names = ', '.join(f'/{v.name}' for v in scenario.fleet)
    raise ScenarioError(
        f"namespace {namespace or '/'} is none of the fleet's vehicles ({names}): run each "
        "vehicle's nodes with -r __ns:=/<vehicle name>"
    )


def load_vehicle_scenario(
    path: str | Path | None, namespace: str, vehicle_radius: float = DEFAULT_VEHICLE_RADIUS
) -> Scenario:
    """The scenario as the vehicle whose nodes run in ``namespace`` sees it (its start and
    goal, the other vehicles as obstacles: :meth:`Scenario.for_vehicle`); a single-vehicle
    scenario as it is. Raises :class:`ScenarioError`."""
    scenario = load_scenario(path)
    return scenario.for_vehicle(vehicle_for_namespace(scenario, namespace), vehicle_radius)


def embedded_scenario_path() -> Path:
    """The installed file of the paper's scenario (what ``load_scenario(None)`` loads)."""
    return Path(str(resources.files('apf_world').joinpath('scenarios/paper.yaml')))


def load_scenario(path: str | Path | None = None) -> Scenario:
    """Load and validate a scenario file; ``None`` or ``''`` gives the paper's scenario.

    The file is read as strict UTF-8 of at most 1 MB and parsed with a bounded YAML
    loader (:mod:`apf_common.safe_yaml`: no duplicate keys, a few aliases, limited
    nesting); every refusal is one :class:`ScenarioError` line that names the file.
    """
    if path is None or str(path) == '':
        file = embedded_scenario_path()
        source = 'paper.yaml (embedded)'
    else:
        file = Path(path)
        source = str(path)
    raw = read_yaml_file(file, source, ScenarioError)
    try:
        return parse_scenario(raw, file.parent)
    except ScenarioError as err:
        raise ScenarioError(f'{source}: {err}') from None
    except RecursionError:
        raise ScenarioError(f'{source}: nested too deeply') from None


def paper_scenario() -> Scenario:
    """The embedded reconstruction of the paper's scenario (Table I, Fig. 3)."""
    return load_scenario(None)
