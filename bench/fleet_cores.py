"""A fleet flown through the cores in-process, in lockstep (bench/bench_fleet.py --cores).

Not a bench itself: the module the fleet bench imports. The vehicles are stepped by the
system's composition (``quad_controller.lockstep.LockstepSystem``); per vehicle, the same
cores as its nodes: the planner (``apf_planner.vehicle_planner``, method hybrid, the
prediction of moving obstacles) every ``REPLAN_PERIOD`` of sim time, around the other
vehicles (circles of the collision radius, with their velocity) by the fleet's rules, as
the planner node applies them: a vehicle on its start or goal left out, and with
``priority`` only the vehicles listed before it, and with ``give_way`` the fleet's
give-way rules (``apf_planner.give_way``: the retreat of a vehicle that gives way in a
passage too narrow for two, the right-hand side rule of head-on meetings); the
controller core
(``quad_controller.flight.FlightController``, with the reactive layer on every other
vehicle) at 50 Hz; the simulator's core
(``quad_sim.simulation.Simulation``) for each vehicle, with a contact between two
vehicles when their collision spheres overlap at a control period (the nodes' simulator
checks at every physics step). The goal counts as reached by the mission's rule
(``apf_common.contracts.hover``).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from apf_planner.give_way import GiveWay, KeepRight
from apf_planner.vehicle_planner import VehiclePlanner, given_way, priority_goals
from apf_world.scenario import Scenario
from apf_world.world import World
from quad_controller.lockstep import (
    LockstepSettings,
    LockstepSystem,
    LockstepVehicle,
    scenario_flight,
)
from quad_model.vehicle import load_vehicle_params, vehicle_radius
from quad_sim.dynamics import QuadrotorDynamics, QuadState
from quad_sim.simulation import Simulation

CONTROL_PERIOD = 0.02  # s (50 Hz, apf_mission's rate)
PHYSICS_STEP = 0.001  # s
REPLAN_PERIOD = 0.5  # s, the planner node's default
WORLD_PERIOD = 0.1  # s between the obstacles handed to each controller
PREDICTION_HORIZON = 3.0  # s, the planner node's default
PREDICTION_SPEED = 1.0  # m/s, the planner node's default
LOCKSTEP = LockstepSettings(CONTROL_PERIOD, PHYSICS_STEP, WORLD_PERIOD, REPLAN_PERIOD)


@dataclass(frozen=True)
class VehicleRun:
    name: str
    reached_at: float | None  # sim s the hover rule held from; None: not reached
    contact: str | None  # what it hit
    goal_error: float  # m, at the end


@dataclass(frozen=True)
class FleetRun:
    vehicles: tuple[VehicleRun, ...]
    closest: float  # m, the smallest distance between two vehicles' centres
    end: float  # sim s
    # (periods, vehicles, 3): every vehicle's position at every control period, m
    track: np.ndarray = field(default_factory=lambda: np.zeros((0, 0, 3)), repr=False)

    @property
    def contacts(self) -> int:
        return sum(v.contact is not None for v in self.vehicles)

    @property
    def all_reached(self) -> bool:
        return all(v.reached_at is not None for v in self.vehicles)

    @property
    def stuck(self) -> int:
        """Vehicles neither at their goal nor hit at the end: held up (a deadlock)."""
        return sum(v.reached_at is None and v.contact is None for v in self.vehicles)


def fly_fleet(
    scenario: Scenario, *, priority: bool = True, max_time: float = 90.0, give_way: bool = True
) -> FleetRun:
    """Fly the fleet of ``scenario`` in lockstep through the cores (see the module's
    docstring); ``priority``: the planners' tie-break (``fleet_priority``); ``give_way``:
    the give-way rules."""
    params = load_vehicle_params(None)
    radius = vehicle_radius(params)
    names = [v.name for v in scenario.vehicles]
    vehicles = []
    for spec in scenario.vehicles:
        seen = scenario.for_vehicle(spec.name, radius)
        start = QuadState.hover([*spec.start, scenario.altitude], params)
        sim = Simulation(QuadrotorDynamics(params), World(scenario, radius), start, PHYSICS_STEP)
        planner = VehiclePlanner(
            seen,
            prediction_horizon=PREDICTION_HORIZON,
            prediction_speed=PREDICTION_SPEED,
            given_way=given_way(names, spec.name, priority),
            give_way=GiveWay(seen, priority_goals(scenario, spec.name, priority))
            if give_way
            else None,
            keep_right=KeepRight(speed=PREDICTION_SPEED) if give_way else None,
        )
        flight = scenario_flight(seen, params, radius)
        vehicles.append(LockstepVehicle(spec.name, flight, sim, planner, goal=spec.goal))
    system = LockstepSystem(
        vehicles, LOCKSTEP, vehicle_radius=radius, repulsive_gain=scenario.planner.repulsive_gain
    )
    track = []
    for _ in range(round(max_time / CONTROL_PERIOD)):
        track.append([v.plant.state.position.copy() for v in vehicles])
        system.step()
        if system.done:
            break
    runs = tuple(
        VehicleRun(
            v.name,
            v.reached_at,
            None
            if v.contact is None
            else f'{v.contact.kind} {v.contact.name} at t = {v.contact.time:.2f} s',
            float(np.linalg.norm(v.plant.state.position[:2] - v.goal)),
        )
        for v in vehicles
    )
    end = (system.period - 1) * CONTROL_PERIOD
    return FleetRun(runs, system.closest, end, np.array(track))
