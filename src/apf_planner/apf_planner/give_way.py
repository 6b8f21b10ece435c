"""The fleet's give-way rule (no ROS): a vehicle that meets a vehicle it gives way to in a
passage too narrow for both backs out of that vehicle's way, waits, then goes on.

A vehicle gives way to the vehicles it plans around (with ``fleet_priority``, those
listed before it; :func:`apf_planner.vehicle_planner.given_way`). Each of them has a
*route*: the path it plans in the static world from where it is to its goal (the
scenario's goals; planned again when the vehicle strays from it). The vehicle's own way
is its plan to its goal around them, as it would fly it (its route when that plan does
not get there). The rule, at each plan (docs/controller.md, 'Give-way and retreat'):

1. **A passage too narrow for two.** A point of the vehicle's own way is *narrow* when
   neither side has room for another vehicle abreast: the point ``abreast`` (the
   vehicle's robot radius + the other's collision radius + ``passing_gap``) off the
   route on that side is not clear of the static world by the robot radius + the
   planner's clearance margin, or the way there is not clear by the robot radius.
2. **A conflict.** A vehicle given way to whose remaining route passes within
   ``abreast`` of a narrow point of the own way ahead, not the same way
   (directions more than 60 degrees apart), unless one of the two is through that
   stretch ``lead`` before the other gets there (arc lengths along the two routes, as
   times at the same speed; twice ``lead`` once it waits, so that the decision does
   not flip).
3. **The retreat.** On a conflict, the vehicle plans to a retreat point instead of its
   goal: the nearest point by the way there (the navigation function's grid, around the
   static world and the other vehicles' discs) that is clear of the static world by the
   robot radius + the clearance margin, ``abreast`` + ``pocket_margin`` off every
   conflicting vehicle's remaining route and ``abreast`` off every other vehicle. It
   keeps that point while it stays clear of those routes.
4. **Going on.** Once no conflict is left (the other vehicle's remaining route no longer
   touches the narrow stretch: it has passed), the vehicle plans to its goal again.

No conflict is ever found on a route without a narrow point, so in the open the rule
costs one route per vehicle and leaves every plan as it was.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass

import numpy as np

from apf_planner.navigation import NavigationFunction, NavigationGrid
from apf_planner.planner import plan
from apf_world.clearance import segment_clearance
from apf_world.scenario import Obstacle, Scenario

SAME_WAY = 0.5  # cos of the largest angle between two routes that go the same way
STILL = 0.1  # m/s: another vehicle slower than this meets any heading head-on
POCKET_BATCH = 512  # candidate retreat points measured at a time, nearest first


@dataclass(frozen=True)
class GiveWaySettings:
    """The rule's distances (m); docs/controller.md, 'Give-way and retreat'."""

    passing_gap: float = 0.3  # between two vehicles' surfaces passing abreast
    lead: float = 1.0  # the own exit this far ahead of the other's entry: go first
    pocket_margin: float = 0.1  # a retreat point this much farther than abreast
    route_step: float = 0.1  # between the points of a route
    reroute: float = 0.5  # a vehicle this far off its route has it planned again
    grid_resolution: float = 0.1  # of the retreat's grid


@dataclass(frozen=True)
class Route:
    """A vehicle's route to ``goal``: points ``route_step`` apart, their arc lengths and
    unit tangents, and (the own route) which points are narrow."""

    goal: np.ndarray
    points: np.ndarray  # (N, 2)
    arc: np.ndarray  # (N,)
    tangents: np.ndarray  # (N, 2)
    narrow: np.ndarray  # (N,) bool

    def remaining(self, position: np.ndarray) -> int:
        """The index of the route's point nearest ``position``."""
        return int(np.argmin(np.hypot(*(self.points - position).T)))


def resampled(path: np.ndarray, step: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``path`` (N, 2) as points at most ``step`` apart: (points, arc, unit tangents)."""
    path = np.asarray(path, dtype=float).reshape(-1, 2)
    seg = np.hypot(*np.diff(path, axis=0).T) if len(path) > 1 else np.zeros(0)
    keep = np.r_[True, seg > 1e-9]
    path = path[keep]
    seg = seg[keep[1:]]
    if len(path) == 1:
        return path, np.zeros(1), np.zeros((1, 2))
    arc = np.r_[0.0, np.cumsum(seg)]
    s = np.linspace(0.0, arc[-1], max(2, math.ceil(arc[-1] / step) + 1))
    points = np.column_stack([np.interp(s, arc, path[:, 0]), np.interp(s, arc, path[:, 1])])
    d = np.gradient(points, axis=0)
    tangents = d / np.maximum(np.hypot(*d.T), 1e-12)[:, None]
    return points, s, tangents


class GiveWay:
    """One vehicle's give-way rule (the module's docstring).

    ``scenario``: the vehicle's (its static obstacles and walls, the planner's settings);
    ``goals``: the goal of each vehicle it gives way to, by name."""

    def __init__(
        self,
        scenario: Scenario,
        goals: Mapping[str, np.ndarray],
        settings: GiveWaySettings | None = None,
    ) -> None:
        self.settings = settings or GiveWaySettings()
        statics = tuple(o for o in scenario.obstacles if not (o.vehicle or o.is_moving))
        self.statics = scenario.with_obstacles(statics)
        self.radius = float(scenario.planner.robot_radius)
        self.margin = float(scenario.planner.clearance_margin)
        radii = [float(o.radius) for o in scenario.obstacles if o.vehicle]
        self.other_radius = max(radii, default=self.radius)
        self.goals = {name: np.asarray(g, dtype=float) for name, g in goals.items()}
        self.routes: dict[str, Route] = {}
        self.retreat: np.ndarray | None = None  # the point it retreats to, None: none
        self.yielding_to: tuple[str, ...] = ()  # the vehicles it waits for
        self.retreats = 0  # retreat points chosen so far

    @property
    def abreast(self) -> float:
        """Centre distance (m) at which two vehicles pass abreast."""
        return self.radius + self.other_radius + self.settings.passing_gap

    # --- routes -----------------------------------------------------------------------
    def route(self, key: str, position: np.ndarray, goal: np.ndarray, narrow: bool) -> Route:
        """The route of ``key`` (a vehicle's name; '' the own) from ``position``: the one
        held while it leads to ``goal`` and passes within ``reroute`` of ``position``."""
        held = self.routes.get(key)
        if held is not None and np.array_equal(held.goal, goal):
            k = held.remaining(position)
            if math.hypot(*(held.points[k] - position)) <= self.settings.reroute:
                return held
        result = plan(self.statics.with_start(position).with_goal(goal), 'hybrid', start=position)
        path = result.waypoints if result.success else np.array([position, goal])
        points, arc, tangents = resampled(np.vstack([path, goal]), self.settings.route_step)
        flags = self.narrow_points(points, tangents) if narrow else np.zeros(len(points), bool)
        route = Route(np.array(goal, dtype=float), points, arc, tangents, flags)
        self.routes[key] = route
        return route

    def narrow_points(self, points: np.ndarray, tangents: np.ndarray) -> np.ndarray:
        """Which ``points`` (N, 2) of a route with ``tangents`` have no room beside them
        for another vehicle abreast, on either side."""
        normals = np.column_stack([-tangents[:, 1], tangents[:, 0]])
        room = np.zeros(len(points), dtype=bool)
        for side in (1.0, -1.0):
            beside = points + side * self.abreast * normals
            at = segment_clearance(self.statics, beside, beside)
            way = segment_clearance(self.statics, points + side * 0.5 * self.abreast * normals,
                                    beside)  # fmt: skip
            room |= (at >= self.radius + self.margin) & (way >= self.radius)
        return ~room

    # --- the rule ---------------------------------------------------------------------
    def target(
        self,
        position: np.ndarray,
        goal: np.ndarray,
        obstacles: Iterable[Obstacle],
        path: np.ndarray | None = None,
    ) -> np.ndarray:
        """Where the vehicle at ``position`` plans to: ``goal``, or the retreat point
        while it gives way (``obstacles``: what it sees now, the other vehicles among
        them; ``path``: the way it would fly to ``goal``, its plan around them; None or
        a plan that does not get there: its route)."""
        position = np.asarray(position, dtype=float)
        goal = np.asarray(goal, dtype=float)
        vehicles = [o for o in obstacles if o.vehicle]
        priority = [o for o in vehicles if o.name in self.goals]
        conflicting = []
        if priority:
            conflicting = self._conflicts(self._own(position, goal, path), position, priority)
        if not conflicting:
            self.retreat, self.yielding_to = None, ()
            return goal
        routes = [self._remaining(o) for o in conflicting]
        if self.retreat is None or not self._clear_of(self.retreat, routes):
            self.retreat = self._pocket(position, routes, conflicting, vehicles)
            self.retreats += self.retreat is not None
        self.yielding_to = tuple(o.name for o in conflicting) if self.retreat is not None else ()
        return goal if self.retreat is None else self.retreat.copy()

    def _remaining(self, other: Obstacle) -> np.ndarray:
        route = self.route(other.name, other.center, self.goals[other.name], narrow=False)
        return np.vstack([other.center, route.points[route.remaining(other.center) :]])

    def _own(self, position: np.ndarray, goal: np.ndarray, path: np.ndarray | None) -> Route:
        """The way the vehicle would go: ``path`` when it gets to ``goal``, else its route."""
        if path is not None and len(path) > 1:
            path = np.asarray(path, dtype=float)[:, :2]
            if math.hypot(*(path[-1] - goal)) <= self.statics.planner.goal_tolerance + 1e-9:
                points, arc, tangents = resampled(path, self.settings.route_step)
                flags = self.narrow_points(points, tangents)
                return Route(goal.copy(), points, arc, tangents, flags)
        return self.route('', position, goal, narrow=True)

    def _conflicts(
        self, own: Route, position: np.ndarray, priority: list[Obstacle]
    ) -> list[Obstacle]:
        k = own.remaining(position)
        narrow = np.flatnonzero(own.narrow[k:]) + k
        if not len(narrow):
            return []
        out = []
        lead = self.settings.lead * (2.0 if self.yielding_to else 1.0)
        for other in priority:
            route = self.route(other.name, other.center, self.goals[other.name], narrow=False)
            j = route.remaining(other.center)
            points, tangents = route.points[j:], route.tangents[j:]
            if len(points) < 2:
                continue  # at its goal: planned around, as any obstacle
            d = np.hypot(*(own.points[narrow][:, None] - points[None]).transpose(2, 0, 1))
            cos = own.tangents[narrow] @ tangents.T
            near = (d < self.abreast) & (cos < SAME_WAY)
            if not near.any():
                continue
            mine, theirs = np.nonzero(near)
            arcs = own.arc[narrow[mine]] - own.arc[k]
            other_arcs = route.arc[j + theirs] - route.arc[j]
            if arcs.max() + self.abreast + lead < other_arcs.min():
                continue  # through the stretch before the other gets there
            if other_arcs.max() + self.abreast + lead < arcs.min():
                continue  # gets there after the other is through
            out.append(other)
        return out

    def _clear_of(self, point: np.ndarray, routes: list[np.ndarray]) -> bool:
        reach = self.abreast + self.settings.pocket_margin
        return all(_polyline_distance(point, r) >= reach for r in routes)

    def _pocket(
        self,
        position: np.ndarray,
        routes: list[np.ndarray],
        conflicting: list[Obstacle],
        vehicles: list[Obstacle],
    ) -> np.ndarray | None:
        """The retreat point (the module's docstring, 3), or None when there is none."""
        s = self.statics.planner
        grid = NavigationGrid(
            self.statics, self.settings.grid_resolution, self.radius, s.influence_distance, 0.0
        )
        gx, gy = np.meshgrid(grid.xs, grid.ys, indexing='ij')
        cells = np.column_stack([gx.ravel(), gy.ravel()])
        safe = grid.clearance > self.radius
        for o in conflicting:  # the way there does not pass through them
            safe &= np.hypot(gx - o.center[0], gy - o.center[1]) > o.radius + self.radius
        start = grid.cell_of(position)
        safe[start] = True
        value = NavigationFunction(grid, safe, start, 0.0).value.ravel()
        ok = np.isfinite(value) & (grid.clearance.ravel() >= self.radius + self.margin)
        for o in vehicles:
            ok &= np.hypot(*(cells - o.center).T) >= self.abreast
        order = np.flatnonzero(ok)[np.argsort(value[ok], kind='stable')]
        reach = self.abreast + self.settings.pocket_margin
        for lo in range(0, len(order), POCKET_BATCH):  # nearest first
            batch = order[lo : lo + POCKET_BATCH]
            clear = np.ones(len(batch), dtype=bool)
            for r in routes:
                clear &= _polyline_distances(cells[batch], r) >= reach
            if clear.any():
                return cells[batch[int(np.argmax(clear))]].copy()
        return None


@dataclass(frozen=True)
class KeepRight:
    """The side rule of the open field (docs/controller.md, 'Give-way and retreat'):
    ORCA's right-hand convention for planners. Two vehicles that meet head-on (headings
    within 60 degrees of opposite, or the other still) and would come within ``abreast``
    of each other over ``horizon`` s (the other at its velocity, the vehicle at ``speed``
    towards its goal) both pass their meeting point (the middle of their closest
    approach) on their right: each plans around a disc of its own, ``disc`` in radius, on
    its left of that point, its edge ``abreast / 2`` less the robot radius short of it.
    Every vehicle applies it to every other, whoever gives way, so that where several
    meet they turn about the meeting point the same way, and each keeps its side from
    replan to replan."""

    horizon: float = 4.0  # s
    speed: float = 1.0  # m/s: the vehicle's own, towards its goal
    passing_gap: float = GiveWaySettings.passing_gap
    disc: float = 0.5  # m
    # cos of the largest angle between the other's heading and the opposite of the own
    # for a meeting to count as head-on (60 degrees)
    head_on: float = 0.5

    def discs(
        self,
        position: np.ndarray,
        goal: np.ndarray,
        vehicles: Iterable[Obstacle],
        robot_radius: float,
    ) -> tuple[Obstacle, ...]:
        """The discs of the vehicle at ``position`` flying to ``goal`` among the other
        ``vehicles``."""
        to_goal = np.asarray(goal, dtype=float) - position
        distance = math.hypot(*to_goal)
        if distance < 1e-9:
            return ()
        u = to_goal / distance
        own = u * self.speed
        out = []
        for o in vehicles:
            abreast = robot_radius + float(o.radius) + self.passing_gap
            p = o.center - position
            w = np.asarray(o.velocity, dtype=float)[:2] - own
            w2 = float(w @ w)
            if w2 < 1e-12:
                continue
            t = min(max(-float(p @ w) / w2, 0.0), self.horizon)
            if t <= 0.0 or math.hypot(*(p + w * t)) >= abreast:
                continue  # moving apart, or passing clear
            v = np.asarray(o.velocity, dtype=float)[:2]
            speed = math.hypot(*v)
            if speed > STILL and -float(v @ u) / speed < self.head_on:
                continue  # crossing, not head-on: the planner's prediction handles it
            meeting = position + 0.5 * (own * t + p + v * t)
            left = np.array([-u[1], u[0]])
            shift = self.disc + max(0.0, 0.5 * abreast - robot_radius)
            out.append(
                Obstacle(
                    f'{o.name}/keep_right',
                    o.repulsive_gain,
                    center=meeting + left * shift,
                    radius=self.disc,
                    vehicle=True,
                )
            )
        return tuple(out)


def _polyline_distances(points: np.ndarray, polyline: np.ndarray) -> np.ndarray:
    """Distance (m) of each of ``points`` (K, 2) to the polyline (N, 2)."""
    if len(polyline) == 1:
        return np.hypot(*(points - polyline[0]).T)
    a, b = polyline[:-1], polyline[1:]
    ab = b - a
    out = np.full(len(points), np.inf)
    length2 = np.maximum(np.sum(ab * ab, axis=1), 1e-18)
    for lo in range(0, len(a), 64):  # bounded memory for long routes
        sa, sab, sl = a[lo : lo + 64], ab[lo : lo + 64], length2[lo : lo + 64]
        t = np.clip(np.einsum('kni,ni->kn', points[:, None] - sa[None], sab) / sl, 0.0, 1.0)
        foot = sa[None] + t[..., None] * sab[None]
        out = np.minimum(out, np.hypot(*(points[:, None] - foot).transpose(2, 0, 1)).min(axis=1))
    return out


def _polyline_distance(point: np.ndarray, polyline: np.ndarray) -> float:
    return float(_polyline_distances(np.atleast_2d(point), polyline)[0])
