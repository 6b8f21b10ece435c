"""The system's composition without ROS: N vehicles' planner, controller and simulation
stepped together, period by period, as the nodes run them in lockstep.

Per vehicle and per control period ``t_k = start_time + k * control_period``: the
obstacles as they are now (the world's, and every other vehicle as a circle of the
collision radius with its velocity, as the simulator publishes ``world/obstacles``) are
handed to the controller every ``world_period``; the planner is asked at every replan
check (``k * replan_period``; after the start-up plan only while the world can change:
moving obstacles or other vehicles) and its plan takes effect ``planning_latency`` later
(the replan-sync rule, docs/interfaces.md 'Replans in lockstep'; 0: at once). A
vehicle that flies on its scans (``sensing``) scans every scan period before anything
else in the period, its controller sees the last scan's obstacles instead of the world's,
and it replans at every check and at once when the scan finds its plan blocked; the
controller answers the odometry of ``t_k`` with a rotor command, held by the vehicle's
simulation over the period. A vehicle's ``sensor`` (``quad_sim.odometry_sensor``, passed
in) stands between the true state and the controller: the controller answers what it hands
out at ``t_k`` (noisy, measured earlier, stamped when measured) and, in a period it hands
out nothing, runs its stale-odometry check and the simulation holds the last command; its
planner plans from the position the sensor last handed out (the true one before any). The
goal counts as reached by the mission's rule (``apf_common.contracts.hover``), on the true
state. Two vehicles whose collision spheres overlap at a period are a contact of both.

The planner and the simulation are passed in (``apf_planner.vehicle_planner``,
``quad_sim.simulation``): the controller's package imports neither (docs/interfaces.md).
"""

from __future__ import annotations

import contextlib
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np

from apf_common.contracts.hover import GoalCriteria, HoverDetector
from apf_world.scenario import Obstacle, Scenario
from apf_world.world import Contact
from quad_controller.flight import FlightController, StepResult
from quad_controller.plan_check import KnownWorld, PlanRefusedError
from quad_controller.reactive import EvasionSettings
from quad_controller.trajectory import ReferencePoint, TrajectoryLimits
from quad_model.vehicle import VehicleParams

VEHICLE = 'vehicle'  # Contact.kind of two vehicles touching


class PlantState(Protocol):
    """What the system reads of a vehicle's state (``quad_sim.dynamics.QuadState``)."""

    position: np.ndarray
    velocity: np.ndarray
    rotation: np.ndarray
    body_rates: np.ndarray

    @property
    def euler(self) -> tuple[float, float, float]: ...


class WorldView(Protocol):
    """The obstacles of a vehicle's world (``apf_world.world.World``)."""

    @property
    def obstacles(self) -> tuple[Obstacle, ...]: ...

    @property
    def has_moving_obstacles(self) -> bool: ...


class Plant(Protocol):
    """A vehicle's simulation (``quad_sim.simulation.Simulation``): its state, the held
    command, its world (None: none) and ``advance(steps)`` physics steps, which returns
    the contact when one happens."""

    world: WorldView | None

    @property
    def state(self) -> PlantState: ...

    @property
    def command(self) -> Sequence[float]: ...

    @command.setter
    def command(self, speeds: Sequence[float]) -> None: ...

    def advance(self, steps: int) -> Contact | None: ...


class Planner(Protocol):
    """A vehicle's planner (``apf_planner.vehicle_planner.VehiclePlanner``)."""

    plans: int

    def waypoints(self, position: np.ndarray, obstacles: Sequence[Obstacle]) -> np.ndarray: ...


class Sensing(Protocol):
    """A vehicle's sensing loop (``apf_planner.sensed.SensedPlanner``), every ``period``
    s: ``sense(t, state)`` scans, updates the map and answers the scan's obstacles for
    the controller and whether the plan is blocked (then the vehicle replans at once)."""

    period: float

    def sense(self, t: float, state: PlantState) -> tuple[tuple[Obstacle, ...], bool]: ...


# What a vehicle's sensor makes of the true odometry of t (a dict with stamp, position,
# velocity, rotation, body_rates): the odometry the controller is given at t (its stamp
# the time it was measured), or None (nothing this period).
Sensor = Callable[[float, dict[str, Any]], dict[str, Any] | None]


@dataclass
class LockstepVehicle:
    """One vehicle of the system: its controller, its simulation, its planner (None: it
    flies the plan it was given) and its goal (None: no goal to reach)."""

    name: str
    flight: FlightController
    plant: Plant
    planner: Planner | None = None
    goal: np.ndarray | None = None
    sensor: Sensor | None = None
    # Flies on its scans (None: it knows the world): the controller sees the last scan's
    # obstacles instead of the world's.
    sensing: Sensing | None = None
    scanned: tuple[Obstacle, ...] = ()
    reached_at: float | None = None  # sim s the hover rule held from
    contact: Contact | None = None
    hover: HoverDetector | None = None
    pending: list[tuple[float, np.ndarray]] = field(default_factory=list)  # (t_e, plan)
    seen: np.ndarray | None = None  # the position its sensor last handed out

    @property
    def done(self) -> bool:
        """At its goal or stopped by a contact."""
        return self.contact is not None or self.reached_at is not None


@dataclass(frozen=True)
class LockstepSettings:
    """The periods of the lockstep (s) and the rule of the replans."""

    control_period: float = 0.02  # the odometry period, one command each
    physics_step: float = 0.001
    world_period: float = 0.1  # between the obstacles handed to each controller
    replan_period: float = 0.5  # between the planner's checks
    planning_latency: float = 0.0  # a plan takes effect this long after its check
    start_time: float = 0.0

    def every(self, period: float) -> int:
        """``period`` in control periods (at least one)."""
        return max(1, round(period / self.control_period))


@dataclass(frozen=True)
class PeriodRecord:
    """What one vehicle did in one period: its true state at ``time``, the controller's
    answer (None: no odometry came and nothing was commanded), its reference and the
    stamp of the odometry it was given (None: none this period; ``time`` without a
    sensor)."""

    vehicle: int
    time: float
    state: PlantState
    result: StepResult | None
    reference: ReferencePoint
    odometry_stamp: float | None = None


def vehicle_obstacle(name: str, state: PlantState, radius: float, gain: float) -> Obstacle:
    """Another vehicle as the planner and the controller see it: a circle of the
    collision radius where it is, with its velocity."""
    return Obstacle(
        name,
        gain,
        center=state.position[:2].copy(),
        radius=radius,
        velocity=state.velocity[:2].copy(),
        vehicle=True,
    )


def scenario_flight(
    scenario: Scenario,
    params: VehicleParams,
    radius: float,
    *,
    limits: TrajectoryLimits | None = None,
    reactive: bool = True,
) -> FlightController:
    """A controller for ``scenario`` as the mission runs it: its plans checked against
    the scenario's world, and (``reactive``) the reactive layer with the walls of the
    field and the trajectory's speed limit."""
    limits = limits or TrajectoryLimits()
    evasion = (
        EvasionSettings.for_scenario(scenario, radius, limits.max_speed) if reactive else None
    )
    return FlightController(params, limits, world=KnownWorld(scenario, radius), evasion=evasion)


class LockstepSystem:
    """The vehicles stepped together in lockstep (see the module's docstring).

    ``vehicle_radius``: the collision radius (m) of the vehicles, for contacts between
    them and for the circles the others see; ``repulsive_gain``: those circles' gain.
    :meth:`step` is one period; :meth:`control` and :meth:`advance` its two halves (the
    commands, then the physics), for a caller that looks at the world in between.
    """

    def __init__(
        self,
        vehicles: Sequence[LockstepVehicle],
        settings: LockstepSettings | None = None,
        *,
        vehicle_radius: float = 0.0,
        repulsive_gain: float = 1.0,
        criteria: GoalCriteria | None = None,
    ) -> None:
        self.vehicles = list(vehicles)
        self.settings = settings or LockstepSettings()
        self.vehicle_radius = float(vehicle_radius)
        self.repulsive_gain = float(repulsive_gain)
        criteria = criteria or GoalCriteria()
        for vehicle in self.vehicles:
            if vehicle.goal is not None and vehicle.hover is None:
                vehicle.hover = HoverDetector(criteria)
        s = self.settings
        self.substeps = max(1, round(s.control_period / s.physics_step))
        self.world_every = s.every(s.world_period)
        self.replan_every = s.every(s.replan_period)
        self.latency = s.every(s.planning_latency) if s.planning_latency > 0.0 else 0
        self.period = 0  # k: the periods stepped
        self.closest = math.inf  # m, the least distance between two vehicles' centres
        self._states: list[PlantState] = []

    @property
    def time(self) -> float:
        """The time of the next period, s."""
        return self.settings.start_time + self.period * self.settings.control_period

    @property
    def done(self) -> bool:
        """Every vehicle with a goal at it or stopped (False when none has a goal)."""
        goals = [v for v in self.vehicles if v.goal is not None]
        return bool(goals) and all(v.done for v in goals)

    def world_can_change(self, index: int) -> bool:
        """Whether vehicle ``index``'s world moves: moving obstacles or other vehicles."""
        vehicle = self.vehicles[index]
        world = vehicle.plant.world
        moving = world is not None and world.has_moving_obstacles
        return moving or len(self.vehicles) > 1 or vehicle.sensing is not None

    def replan_due(self, index: int) -> bool:
        """Whether vehicle ``index`` has a replan check this period: a check time, and the
        start-up plan or a world that can change."""
        if self.vehicles[index].planner is None or self.period % self.replan_every:
            return False
        return self.period == 0 or self.world_can_change(index)

    def obstacles(self, index: int) -> tuple[Obstacle, ...]:
        """Vehicle ``index``'s obstacles now: its world's (flying on its scans: the last
        scan's) and the other vehicles."""
        vehicle = self.vehicles[index]
        world = vehicle.plant.world
        own = world.obstacles if world is not None else ()
        if vehicle.sensing is not None:
            own = vehicle.scanned
        others = tuple(
            vehicle_obstacle(v.name, self._states[j], self.vehicle_radius, self.repulsive_gain)
            for j, v in enumerate(self.vehicles)
            if j != index
        )
        return own + others if others else own

    def control(self) -> list[PeriodRecord]:
        """The first half of a period: every vehicle's obstacles, replan and command."""
        t = self.time
        k = self.period
        self._states = [v.plant.state for v in self.vehicles]
        records = []
        for i, vehicle in enumerate(self.vehicles):
            if vehicle.contact is not None:
                continue
            state = self._states[i]
            blocked = self._scan(vehicle, t, state)
            odom = self._sense(vehicle, t, state)
            sees_world = vehicle.plant.world is not None or len(self.vehicles) > 1
            obstacles: tuple[Obstacle, ...] | None = None
            if sees_world and k % self.world_every == 0:
                obstacles = self.obstacles(i)
                vehicle.flight.set_obstacles(t, obstacles)
            if self.replan_due(i) or blocked:
                obstacles = self.obstacles(i) if obstacles is None else obstacles
                seen = state.position if vehicle.seen is None else vehicle.seen
                self._replan(vehicle, seen, obstacles)
            self._take_effect(vehicle, t)
            result, stamp = self._answer(vehicle, t, state, odom)
            if result is not None:
                vehicle.plant.command = result.rotor_speeds
            if vehicle.hover is not None and vehicle.reached_at is None:
                speed = float(np.linalg.norm(state.velocity))
                if vehicle.hover.update(t, state.position[:2], speed, vehicle.goal):
                    vehicle.reached_at = vehicle.hover.holding_since
            reference = vehicle.flight.reference(t) if result is None else result.reference
            records.append(PeriodRecord(i, t, state, result, reference, stamp))
        return records

    def advance(self) -> None:
        """The second half of a period: contacts between vehicles, then the physics."""
        t = self.time
        states = self._states
        for i in range(len(self.vehicles)):
            for j in range(i + 1, len(self.vehicles)):
                d = float(np.linalg.norm(states[i].position - states[j].position))
                self.closest = min(self.closest, d)
                if d < 2.0 * self.vehicle_radius:
                    for a, b in ((i, j), (j, i)):
                        vehicle = self.vehicles[a]
                        if vehicle.contact is None:
                            position = tuple(float(x) for x in states[a].position)
                            vehicle.contact = Contact(VEHICLE, self.vehicles[b].name, t, position)
        for vehicle in self.vehicles:
            if vehicle.contact is None:
                contact = vehicle.plant.advance(self.substeps)
                if contact is not None:
                    vehicle.contact = contact
        self.period += 1

    def step(self) -> list[PeriodRecord]:
        """One period: the commands, then the physics."""
        records = self.control()
        self.advance()
        return records

    def run(self, duration: float) -> list[PeriodRecord]:
        """Step for ``duration`` s, or until every vehicle with a goal is done."""
        records: list[PeriodRecord] = []
        for _ in range(round(duration / self.settings.control_period)):
            records += self.step()
            if self.done:
                break
        return records

    def _scan(self, vehicle: LockstepVehicle, t: float, state: PlantState) -> bool:
        """The vehicle's sensing loop when a scan is due: whether its plan is blocked."""
        sensing = vehicle.sensing
        if sensing is None or self.period % self.settings.every(sensing.period):
            return False
        vehicle.scanned, blocked = sensing.sense(t, state)
        return blocked

    def _replan(
        self, vehicle: LockstepVehicle, position: np.ndarray, obstacles: Sequence[Obstacle]
    ) -> None:
        points = vehicle.planner.waypoints(position[:2], obstacles)
        if len(points):
            effective = self.period + self.latency
            vehicle.pending.append((effective, points))

    def _take_effect(self, vehicle: LockstepVehicle, t: float) -> None:
        """Hand the controller the plans whose time has come (the newest wins)."""
        while vehicle.pending and vehicle.pending[0][0] <= self.period:
            _, points = vehicle.pending.pop(0)
            with contextlib.suppress(PlanRefusedError):  # refused: flies the previous one
                vehicle.flight.set_plan(points, t)

    def _sense(
        self, vehicle: LockstepVehicle, t: float, state: PlantState
    ) -> dict[str, Any] | None:
        """What the vehicle's sensor hands out at ``t`` (None: nothing; no sensor: None,
        the true state is answered)."""
        if vehicle.sensor is None:
            return None
        odom = vehicle.sensor(
            t,
            {
                'stamp': t,
                'position': state.position.copy(),
                'velocity': state.velocity.copy(),
                'rotation': state.rotation.copy(),
                'body_rates': state.body_rates.copy(),
            },
        )
        if odom is not None:
            vehicle.seen = np.asarray(odom['position'], dtype=float)
        return odom

    def _answer(
        self, vehicle: LockstepVehicle, t: float, state: PlantState, odom: dict[str, Any] | None
    ) -> tuple[StepResult | None, float | None]:
        """The controller's answer to the odometry of ``t`` (the true state without a
        sensor, else what it handed out: ``odom``) and that odometry's stamp (None: none
        came)."""
        if vehicle.sensor is None:
            return vehicle.flight.on_odometry(
                t, t, state.position, state.velocity, state.rotation, state.body_rates
            ), t
        if odom is None:
            return vehicle.flight.on_timer(t), None
        return vehicle.flight.on_odometry(
            t, odom['stamp'], odom['position'], odom['velocity'], odom['rotation'],
            odom['body_rates'],
        ), odom['stamp']  # fmt: skip
