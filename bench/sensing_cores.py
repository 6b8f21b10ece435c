"""One vehicle flown through the cores in lockstep, knowing its world or flying on its
LiDAR's scans (bench/bench_sensing.py, test/test_sensing_flight.py).

Not a bench itself: the module the sensing bench and its tests import. The same cores as
the nodes, composed by ``quad_controller.lockstep.LockstepSystem``: the planner (method
hybrid) every ``fleet_cores.REPLAN_PERIOD`` of sim time; the controller core with the
reactive layer at 50 Hz; the simulator's core. Flying on its scans (``sensing: {mode:
lidar}``), the vehicle's planner is ``apf_planner.sensed.SensedPlanner`` (told nothing of
the world but its field, it builds the map from the scans of ``apf_world.lidar`` ray-cast
against the simulator's world), its controller checks plans against the field alone, cuts
corners by ``corner_tolerance`` only and sees the scan's nearest returns. Knowing it, the
planner is the fleet's ``VehiclePlanner`` (the mission's flight). Every flight is judged
against the true world by :func:`true_clearance`, which measures the flown track itself,
not the simulator's contact check.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

# The fleet bench's lockstep (apf_mission's rates, the planner node's replan period).
from fleet_cores import LOCKSTEP, PHYSICS_STEP

from apf_planner.mapping import (
    LogOddsGrid,
    MappingSettings,
    MapQuality,
    map_quality,
    truth_clearance,
)
from apf_planner.sensed import SensedPlanner
from apf_planner.vehicle_planner import VehiclePlanner
from apf_world.clearance import source_clearances
from apf_world.geometry import polyline_length
from apf_world.lidar import scan_world
from apf_world.scenario import Scenario
from apf_world.sensing import told_world
from apf_world.world import World
from quad_controller.lockstep import (
    LockstepSystem,
    LockstepVehicle,
    scenario_flight,
)
from quad_controller.trajectory import TrajectoryLimits
from quad_model.vehicle import load_vehicle_params, vehicle_radius
from quad_sim.dynamics import QuadrotorDynamics, QuadState
from quad_sim.simulation import Simulation

# Flying on the scans, the controller knows no obstacle to give a corner room: it cuts
# every corner by corner_tolerance at most, as a known world's tight corners.
SENSED_LIMITS = TrajectoryLimits(open_corner_tolerance=TrajectoryLimits().corner_tolerance)


@dataclass(frozen=True)
class Flight:
    """One flight: when the hover rule held (None: not reached), the simulator's contact
    (None: none), the track's least clearance to the true world (m, from the vehicle's
    sphere), its length (m), the plans made, the replans a scan found blocked, and the map
    built (None: the world was known)."""

    reached_at: float | None
    contact: str | None
    clearance: float
    length: float
    plans: int
    blocked: int
    grid: LogOddsGrid | None
    track: np.ndarray

    @property
    def collided(self) -> bool:
        return self.contact is not None or self.clearance < 0.0


def true_clearance(scenario: Scenario, track: np.ndarray, radius: float) -> float:
    """The least distance (m) from the vehicle's sphere along the flown ``track`` (N, 2),
    segment by segment, to the true world's static obstacles, map and walls: < 0 a
    collision. Independent of the simulator's own check."""
    truth = scenario.with_obstacles(tuple(o for o in scenario.obstacles if not o.is_moving))
    d = source_clearances(truth, track[:-1], track[1:], radius + 1.0)
    return float(d.min()) - radius


def fly(
    scenario: Scenario,
    *,
    sensed: bool | None = None,
    max_time: float = 120.0,
    mapping: MappingSettings | None = None,
) -> Flight:
    """Fly ``scenario``'s single vehicle in lockstep (see the module's docstring):
    ``sensed`` True on its scans, False knowing the world, None as the scenario says."""
    sensed = scenario.sensing.lidar if sensed is None else sensed
    params = load_vehicle_params(None)
    radius = vehicle_radius(params)
    world = World(scenario, radius)
    start = QuadState.hover([*scenario.start, scenario.altitude], params)
    sim = Simulation(QuadrotorDynamics(params), world, start, PHYSICS_STEP)
    if sensed:
        lidar = scenario.sensing.lidar_settings()
        mapping = mapping or MappingSettings(unknown_is_free=scenario.sensing.unknown == 'free')

        def scans(t, position, yaw):
            return scan_world(world, lidar, position, yaw, t)

        planner = SensedPlanner(
            scenario, scans, lidar.period, mapping=mapping, vehicle_radius=radius
        )
        flight = scenario_flight(told_world(scenario), params, radius, limits=SENSED_LIMITS)
        vehicle = LockstepVehicle('', flight, sim, planner, goal=scenario.goal, sensing=planner)
    else:
        planner = VehiclePlanner(scenario)
        flight = scenario_flight(scenario, params, radius)
        vehicle = LockstepVehicle('', flight, sim, planner, goal=scenario.goal)
    system = LockstepSystem([vehicle], LOCKSTEP, vehicle_radius=radius)
    records = system.run(max_time)
    track = np.array([r.state.position[:2] for r in records])
    contact = vehicle.contact
    return Flight(
        vehicle.reached_at,
        None if contact is None else f'{contact.kind} {contact.name} at t = {contact.time:.2f} s',
        true_clearance(scenario, track, radius),
        polyline_length(track),
        planner.plans,
        planner.blocked if sensed else 0,
        planner.grid if sensed else None,
        track,
    )


def quality(scenario: Scenario, flight: Flight) -> MapQuality:
    """The built map's :class:`apf_planner.mapping.MapQuality` against the truth."""
    return map_quality(flight.grid, truth_clearance(scenario, flight.grid))
