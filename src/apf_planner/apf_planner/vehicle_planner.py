"""One vehicle's planner, as its planner node runs it (no ROS): the fleet's rules and the
path it publishes.

The fleet's rules (docs/planner.md, 'A fleet'): each vehicle plans around the others as
circle obstacles, except those that give way to it (with ``fleet_priority``, the
vehicles listed after it: the tie-break) and one that crowds its position or its goal (a
path could not start or end clear of it; the reactive layer keeps the two apart
meanwhile). A vehicle that meets one it gives way to in a passage too narrow for both
plans to a retreat point off that vehicle's route instead of its goal, until it has
passed (:mod:`apf_planner.give_way`). A plan whose path ends on an obstacle or a wall is
published up to the point before.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from typing import Any

import numpy as np

from apf_planner.give_way import GiveWay, KeepRight
from apf_planner.planner import PlanResult, plan
from apf_world.scenario import Obstacle, PlannerSettings, Scenario

# m beyond robot_radius + clearance_margin: another vehicle this near the start or the goal
# is left out of a plan (crowds_an_end).
VEHICLE_END_ROOM = 0.2


def given_way(names: Sequence[str], vehicle: str, priority: bool) -> frozenset[str]:
    """The vehicles of a fleet (``names``, in fleet order) that give way to ``vehicle``:
    with the tie-break (``priority``) those listed after it, without it none."""
    if not priority:
        return frozenset()
    return frozenset(names[list(names).index(vehicle) + 1 :])


def priority_goals(fleet: Scenario, vehicle: str, priority: bool) -> dict[str, np.ndarray]:
    """The goals of the vehicles of ``fleet`` that ``vehicle`` gives way to (those it
    plans around: all but the ones that give way to it), by name."""
    names = [v.name for v in fleet.vehicles]
    yielding = given_way(names, vehicle, priority)
    return {
        v.name: np.asarray(v.goal, dtype=float)
        for v in fleet.vehicles
        if v.name != vehicle and v.name not in yielding
    }


def crowds_an_end(other: Obstacle, ends: Iterable[np.ndarray], settings: PlannerSettings) -> bool:
    """True when ``other`` (a vehicle) is too near one of ``ends`` (the position and the
    goal) for a path to start or end clear of it."""
    reach = settings.robot_radius + settings.clearance_margin + VEHICLE_END_ROOM
    return any(float(other.signed_distance(end)[0]) <= reach for end in ends)


def planned_around(
    obstacles: Iterable[Obstacle],
    given_way: frozenset[str],
    ends: Sequence[np.ndarray],
    settings: PlannerSettings,
) -> tuple[Obstacle, ...]:
    """The obstacles a plan goes around: all but the vehicles that give way and those
    that crowd an end."""
    return tuple(
        o
        for o in obstacles
        if not (o.vehicle and (o.name in given_way or crowds_an_end(o, ends, settings)))
    )


def published_waypoints(result: PlanResult) -> np.ndarray:
    """The waypoints (N, 2) a plan publishes: a collided path up to the point before."""
    return result.waypoints[:-1] if result.collided else result.waypoints


def plan_by_the_rules(
    scenario: Scenario,
    method: str,
    position: np.ndarray,
    obstacles: Sequence[Obstacle],
    given_way: frozenset[str],
    give_way: GiveWay | None,
    keep_right: KeepRight | None = None,
    **options: Any,
) -> tuple[PlanResult, np.ndarray]:
    """One vehicle's plan from ``position`` by the fleet's rules, and where it goes: to
    the scenario's goal around ``obstacles`` (less the vehicles that give way to it and
    those that crowd an end), or, when ``give_way`` says it must give way, to its retreat
    point. ``options``: :func:`apf_planner.planner.plan`'s."""
    goal = np.asarray(scenario.goal, dtype=float)

    def towards(target: np.ndarray) -> PlanResult:
        around = tuple(obstacles)
        if keep_right is not None:
            others = [o for o in around if o.vehicle]
            around += keep_right.discs(position, target, others, scenario.planner.robot_radius)
        kept = planned_around(around, given_way, (position, target), scenario.planner)
        ahead = scenario.with_obstacles(kept).with_start(position).with_goal(target)
        return plan(ahead, method, start=position, **options)

    result = towards(goal)
    if give_way is None:
        return result, goal
    target = give_way.target(position, goal, obstacles, result.waypoints)
    if target is goal or np.array_equal(target, goal):
        return result, goal
    return towards(target), target


class VehiclePlanner:
    """Plans for one vehicle of ``scenario`` (its own start and goal: the scenario of
    ``Scenario.for_vehicle``) from where it is, around the obstacles as they are;
    ``give_way``: the rule that turns it off the way of the vehicles it gives way to
    (None: it never retreats)."""

    def __init__(
        self,
        scenario: Scenario,
        *,
        method: str = 'hybrid',
        prediction_horizon: float = 0.0,
        prediction_speed: float = 0.0,
        given_way: frozenset[str] = frozenset(),
        give_way: GiveWay | None = None,
        keep_right: KeepRight | None = None,
    ) -> None:
        self.scenario = scenario
        self.method = method
        self.prediction_horizon = prediction_horizon
        self.prediction_speed = prediction_speed
        self.given_way = given_way
        self.give_way = give_way
        self.keep_right = keep_right
        self.plans = 0

    def plan(self, position: np.ndarray, obstacles: Iterable[Obstacle]) -> PlanResult:
        """A plan from ``position`` (x, y) around ``obstacles`` (by the fleet's rules)."""
        self.plans += 1
        result, _ = plan_by_the_rules(
            self.scenario,
            self.method,
            position,
            tuple(obstacles),
            self.given_way,
            self.give_way,
            self.keep_right,
            prediction_horizon=self.prediction_horizon,
            prediction_speed=self.prediction_speed,
        )
        return result

    def waypoints(self, position: np.ndarray, obstacles: Iterable[Obstacle]) -> np.ndarray:
        """The published path of :meth:`plan` as waypoints (N, 3) at the scenario's
        altitude (N may be 0)."""
        points = published_waypoints(self.plan(position, obstacles))
        return np.column_stack([points, np.full(len(points), self.scenario.altitude)])
