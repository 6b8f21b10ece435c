"""Wind, drag and gusts: the stack flown where real quadrotors fly, against RotorPy in the
same run (docs/controller.md, 'The realism benchmark').

Seeded fields (the paper's, random ones and traps of ``bench/planner_fields.py``, a
moving obstacle crossing the line of ``bench/bench_moving.py``), flown through the cores
in lockstep as the nodes run them (``quad_controller.lockstep.LockstepSystem``: the
planner, method hybrid, robot radius 0.37 m; the controller core with its plan checks and
reactive layer at 50 Hz; the simulator's core at 1 ms RK4 with its aerodynamics, the
steady wind and the seeded Dryden gusts of ``quad_sim.gusts``). The vehicle first hovers
``SETTLE`` s at the start while the wind picks up (from nothing to full over ``RAMP`` s:
a vehicle that took off there, not one the full wind hits at once), then the planner's
plan is flown; the goal counts as reached by the mission's rule.

Conditions: still air (the paper's model, no drag: today's flights), then with the
aerodynamics on a steady wind of 3 or 6 m/s (its direction drawn per field) alone and with
light and moderate gusts, with a perfect sensor; then the odometry of
``quad_sim.odometry_sensor`` (position noise 1 or 3 cm with 5/3 of it in m/s on velocity
and 1/3 of it in rad on attitude, delays of 20 and 60 ms: whole 20 ms odometry periods,
60 standing for 50) in still air and in 6 m/s with moderate gusts, and the target cell.
The tracking error is measured against the truth at the time the odometry the controller
answered was measured (a late sensor delays the flight; that is not an error off the
reference). Controllers, in the same run: the paper's PD (``pd``), the integral with
anti-windup (``integral``, with a perfect sensor and in the target cell) and the
disturbance observer (``observer``), both at the paper's gains, the observer with
stiffer gains (``stiff``: kp 4, kd 3, attitude poles at 10 rad/s, tilt limit 0.6 rad) and
the observer with the controller node's ``gust`` gain set (``gust``,
``quad_controller.gain_sets``). In gusts the goal counts by the mission's rule for gusts
(``GoalCriteria.in_gusts``: the hold's mean speed).
The anchor, in the same run: RotorPy 3.0.0's ``SE3Control`` flying the reference the paper's
PD flew in still air (the same design of the same plan) in RotorPy's own ``Multirotor``
with ``aero=True`` at 100 Hz, in the same steady wind and the same gusts (RotorPy's
``DrydenWind`` needs torch, which is not installed: the project's gusts of the same seed,
drawn at 1 ms and averaged over each of RotorPy's steps, are set as its state's wind;
with a sensor, the same sensor model at RotorPy's 10 ms step, and its controller, like the
project's, takes the reference at the odometry's stamp).

Per condition and controller: fields reached, collisions, the least clearance of the
vehicle's surface to a solid (obstacles, walls, the ground), the tracking error against the
reference (RMSE and max, from the plan to the end of the flight) and the time to the goal
over the same controller's in still air.

    .venv/bin/python bench/bench_realism.py [--quick] [--seed N] [--jobs N]
"""

from __future__ import annotations

import argparse
import math
import multiprocessing
import platform
import statistics
import time
from dataclasses import dataclass, field

import numpy as np
from bench_aero import rotorpy_params
from bench_moving import make_field as moving_field
from planner_fields import make_field

from apf_common.contracts.hover import GoalCriteria, HoverDetector
from apf_planner.vehicle_planner import VehiclePlanner
from apf_world.air import NO_GUSTS
from apf_world.flight_settings import GUST_GAINS
from apf_world.scenario import Scenario, parse_scenario
from apf_world.world import World
from quad_controller.control import (
    NestedPDController,
    PositionGains,
    attitude_gains_from_poles,
)
from quad_controller.disturbance import DisturbanceSettings
from quad_controller.flight import FlightController
from quad_controller.gain_sets import GAIN_SETS
from quad_controller.lockstep import LockstepSettings, LockstepSystem, LockstepVehicle
from quad_controller.plan_check import KnownWorld
from quad_controller.reactive import EvasionSettings
from quad_controller.trajectory import TrajectoryLimits
from quad_model.rotation import quaternion_from_rotation, rotation_from_quaternion
from quad_model.vehicle import VehicleParams, load_vehicle_params, vehicle_radius
from quad_sim.aerodynamics import HUMMINGBIRD, vehicle_dynamics
from quad_sim.dynamics import QuadState
from quad_sim.gusts import GustyWind, gusty_wind
from quad_sim.odometry_sensor import OdometrySensor, OdometrySettings
from quad_sim.simulation import Simulation

ROBOT_RADIUS = 0.37  # m, the planner's robot (the paper scenario's)
CONTROL_PERIOD = 0.02  # s, apf_mission's odometry rate
PHYSICS_STEP = 0.001  # s
ROTORPY_STEP = 0.01  # s, RotorPy's own simulation rate
SETTLE = 8.0  # s of hover at the start, in the wind, before the plan
RAMP = 3.0  # s: the wind (steady and gusts) grows from nothing to full over the settle's start
MAX_FLIGHT = 60.0  # s of sim time after the plan
SENSOR_SEED = 7
LOCKSTEP = dict(control_period=CONTROL_PERIOD, physics_step=PHYSICS_STEP)


@dataclass(frozen=True)
class Condition:
    """The air and the odometry of one cell of the grid."""

    wind: float = 0.0  # m/s, steady; 0 with no gusts: still air, the paper's model
    gusts: str = 'none'
    noise: float = 0.0  # m, the position noise's sigma (velocity and attitude scaled to it)
    delay: float = 0.0  # s, from measurement to the controller

    @property
    def air(self) -> str:
        if self.wind == 0.0 and self.gusts == 'none':
            return 'still air'
        return f'{self.wind:g} m/s' + ('' if self.gusts == 'none' else f' + {self.gusts}')

    @property
    def name(self) -> str:
        if self.odometry.perfect:
            return self.air
        return f'{self.air}, {100 * self.noise:g} cm, {1000 * self.delay:g} ms'

    @property
    def aerodynamics(self) -> bool:
        return self.air != 'still air'

    @property
    def odometry(self) -> OdometrySettings:
        """The sensor: ``noise`` on position, 5/3 of it in m/s on velocity and 1/3 of it
        in rad on attitude (0.03 m, 0.05 m/s, 0.01 rad: the issue's example), ``delay``."""
        return OdometrySettings(
            position_noise=self.noise, velocity_noise=self.noise * 5.0 / 3.0,
            attitude_noise=self.noise / 3.0, delay=self.delay, seed=SENSOR_SEED,
        )  # fmt: skip

    def sensor(self) -> OdometrySensor | None:
        return None if self.odometry.perfect else OdometrySensor(self.odometry, CONTROL_PERIOD)


@dataclass(frozen=True)
class Controller:
    """A controller configuration of the bench."""

    name: str
    rejection: str = 'none'
    kp: float = 1.0
    kd: float = 1.0
    attitude_bandwidth: float = 6.0
    max_tilt: float = 0.35
    limit: float = DisturbanceSettings.limit
    observer_bandwidth: float = DisturbanceSettings.observer_bandwidth
    motor_pole: float = 0.0  # > 0: the attitude loop feeds back the motors' lag

    def core(self, params: VehicleParams) -> NestedPDController:
        gains = PositionGains((self.kp,) * 3, (self.kd,) * 3)
        attitude = attitude_gains_from_poles(
            params, self.attitude_bandwidth, motor_pole=self.motor_pole
        )
        disturbance = DisturbanceSettings(
            self.rejection, observer_bandwidth=self.observer_bandwidth, limit=self.limit
        )
        return NestedPDController(params, gains, attitude, self.max_tilt, disturbance=disturbance)


GUST = GAIN_SETS[GUST_GAINS]
CONTROLLERS = (
    Controller('pd'),
    Controller('integral', 'integral'),
    Controller('observer', 'observer'),
    Controller('stiff', 'observer', kp=4.0, kd=3.0, attitude_bandwidth=10.0, max_tilt=0.6),
    Controller(
        'gust',
        'observer',
        kp=GUST['position_kp_xy'],
        kd=GUST['position_kd_xy'],
        attitude_bandwidth=GUST['attitude_bandwidth'],
        max_tilt=GUST['max_tilt'],
        limit=GUST['disturbance_limit'],
        observer_bandwidth=GUST['disturbance_observer_bandwidth'],
        motor_pole=GUST['attitude_motor_pole'],
    ),  # the controller node's gains: gust
)
ROTORPY = 'rotorpy se3'


class RampedWind:
    """The steady wind and its gusts (:class:`quad_sim.gusts.GustyWind`'s interface),
    scaled from 0 to 1 over the first ``RAMP`` s."""

    def __init__(self, wind: tuple[float, float, float], gusts: GustyWind | None) -> None:
        self.wind = wind
        self.gusts = gusts
        self.steps = 0

    def winds(self, steps: int) -> list[tuple[float, float, float]]:
        full = self.gusts.winds(steps) if self.gusts is not None else [self.wind] * steps
        out = []
        for w in full:
            self.steps += 1
            k = min(1.0, self.steps * PHYSICS_STEP / RAMP)
            out.append((k * w[0], k * w[1], k * w[2]))
        return out


@dataclass
class Run:
    reached: bool
    collided: bool  # in the settle or the flight
    clearance: float  # m, least over the flight (settle included)
    rmse: float  # m, tracking from the plan on
    max_error: float
    time_to_goal: float | None  # s from the plan
    reference: dict = field(default_factory=dict)  # the reference flown (pd in still air)
    in_settle: bool = False  # collided while holding the start

    @property
    def mark(self) -> str:
        """R reached, S hit something holding the start, C in flight, - neither."""
        if self.reached:
            return 'R'
        if self.collided:
            return 'S' if self.in_settle else 'C'
        return '-'


def fields(seed: int, quick: bool) -> list[Scenario]:
    """The seeded fields: the paper's, random, traps and a moving obstacle."""
    picks = [('paper', 0), ('circles', 0), ('polygons', 0), ('u_trap', 0), ('slalom', 0)]
    if quick:
        picks = [('paper', 0), ('circles', 0), ('u_trap', 0)]
    out = []
    for cls, index in picks:
        raw = make_field(seed, cls, index, ROBOT_RADIUS)
        raw['planner'] = {'robot_radius': ROBOT_RADIUS}
        out.append(parse_scenario(raw))
    rng = np.random.default_rng([seed, 99])
    out.append(moving_field('crossing', ROBOT_RADIUS, rng))
    return out


def wind_vector(scenario: Scenario, speed: float, seed: int) -> tuple[float, float, float]:
    """The steady wind of ``speed`` in a direction drawn from the field's name and seed."""
    rng = np.random.default_rng([seed, sum(map(ord, scenario.name))])
    angle = float(rng.uniform(0.0, 2.0 * math.pi))
    return speed * math.cos(angle), speed * math.sin(angle), 0.0


def gusts_for(
    scenario: Scenario, condition: Condition, seed: int
) -> tuple[tuple[float, float, float], RampedWind | None]:
    """The steady wind and the wind of each physics step (None in still air)."""
    wind = wind_vector(scenario, condition.wind, seed)
    if not condition.aerodynamics:
        return wind, None
    gusts = gusty_wind(condition.gusts, seed, scenario.altitude, wind, PHYSICS_STEP)
    return wind, RampedWind(wind, gusts)


def _settled(
    scenario: Scenario,
    flight: FlightController,
    condition: Condition,
    seed: int,
    sensor: OdometrySensor | None,
) -> tuple[QuadState, RampedWind | None, float]:
    """Hover at the start for SETTLE s in the condition's air (no world: the vehicle holds
    where it is), the least clearance it kept; the state and the gusts as they are then."""
    params = flight.params
    radius = vehicle_radius(params)
    world = World(scenario, radius)
    wind, gusts = gusts_for(scenario, condition, seed)
    dynamics = vehicle_dynamics(params, condition.aerodynamics, wind)
    start = [float(scenario.start[0]), float(scenario.start[1]), scenario.altitude]
    sim = Simulation(dynamics, None, QuadState.hover(start, params), PHYSICS_STEP, gusts=gusts)
    vehicle = LockstepVehicle('vehicle', flight, sim, sensor=sensor)
    system = LockstepSystem([vehicle], LockstepSettings(**LOCKSTEP))
    clearance = math.inf
    for _ in range(round(SETTLE / CONTROL_PERIOD)):
        system.step()
        clearance = min(clearance, world.nearest(sim.state.position)[0])
        if clearance < 0.0:
            break
    return sim.state, gusts, clearance


def fly(scenario: Scenario, controller: Controller, condition: Condition, seed: int) -> Run:
    """One flight through the cores (see the module's docstring)."""
    params = load_vehicle_params(None)
    radius = vehicle_radius(params)
    limits = TrajectoryLimits()
    evasion = EvasionSettings.for_scenario(scenario, radius, limits.max_speed)
    flight = FlightController(
        params, limits, controller.core(params), world=KnownWorld(scenario, radius),
        evasion=evasion,
    )  # fmt: skip
    sensor = condition.sensor()
    state, gusts, clearance = _settled(scenario, flight, condition, seed, sensor)
    if clearance < 0.0:
        return Run(False, True, clearance, math.nan, math.nan, None, in_settle=True)
    world = World(scenario, radius)
    wind = wind_vector(scenario, condition.wind, seed)
    dynamics = vehicle_dynamics(params, condition.aerodynamics, wind)
    sim = Simulation(dynamics, world, state, PHYSICS_STEP, gusts=gusts)
    vehicle = LockstepVehicle(
        'vehicle', flight, sim, VehiclePlanner(scenario), scenario.goal, sensor=sensor
    )
    settings = LockstepSettings(**LOCKSTEP, start_time=SETTLE)
    criteria = GoalCriteria().in_gusts(condition.gusts != NO_GUSTS)
    system = LockstepSystem([vehicle], settings, vehicle_radius=radius, criteria=criteria)
    errors, reference = [], {'t': [], 'p': [], 'v': [], 'a': [], 'j': []}
    truth: dict[int, np.ndarray] = {}  # period -> the true position then
    for _ in range(round(MAX_FLIGHT / CONTROL_PERIOD)):
        record = system.control()[0]
        ref = record.reference
        truth[round(record.time / CONTROL_PERIOD)] = record.state.position.copy()
        if record.odometry_stamp is not None:
            # Against the truth when the odometry answered was measured: a late sensor
            # delays the flight, which is not an error off the reference.
            then = truth.get(round(record.odometry_stamp / CONTROL_PERIOD))
            if then is not None:
                errors.append(float(np.linalg.norm(then - ref.position)))
        clearance = min(clearance, world.nearest(record.state.position)[0])
        for key, value in zip('tpvaj', (record.time - SETTLE, ref.position, ref.velocity,
                                        ref.acceleration, ref.jerk), strict=True):  # fmt: skip
            reference[key].append(np.copy(value))
        if vehicle.reached_at is not None:
            break
        system.advance()
        if vehicle.contact is not None:
            clearance = min(clearance, world.nearest(sim.state.position)[0])
            break
    e = np.array(errors) if errors else np.array([math.nan])
    reached = vehicle.reached_at is not None
    time_to_goal = vehicle.reached_at - SETTLE if reached else None
    rmse = float(np.sqrt(np.mean(e**2)))
    arrays = {k: np.array(v) for k, v in reference.items()}
    return Run(reached, vehicle.contact is not None, clearance, rmse, float(e.max()),
               time_to_goal, arrays)  # fmt: skip


def _flat(reference: dict, t: float) -> dict:
    """RotorPy's flat outputs of the recorded reference at ``t`` s from the plan (before
    it: at rest at its start; after it: at rest at its end)."""
    times = reference['t']
    k = int(np.clip(np.searchsorted(times, t) - 1, 0, len(times) - 2))
    w = float(np.clip((t - times[k]) / (times[k + 1] - times[k]), 0.0, 1.0))
    moving = times[0] <= t <= times[-1]

    def at(key: str) -> np.ndarray:
        value = (1.0 - w) * reference[key][k] + w * reference[key][k + 1]
        return value if moving or key == 'p' else np.zeros(3)

    zero = np.zeros(3)
    return {'x': at('p'), 'x_dot': at('v'), 'x_ddot': at('a'), 'x_dddot': at('j'),
            'x_ddddot': zero, 'yaw': 0.0, 'yaw_dot': 0.0, 'yaw_ddot': 0.0}  # fmt: skip


def _sensed(sensor: OdometrySensor | None, t: float, state: dict) -> dict | None:
    """RotorPy's state as the sensor hands it out at ``t`` (None: nothing this step)."""
    if sensor is None:
        return {'stamp': t, **state}
    rotation = rotation_from_quaternion(state['q'])
    odom = sensor(t, {'stamp': t, 'position': state['x'], 'velocity': state['v'],
                      'rotation': rotation, 'body_rates': state['w']})  # fmt: skip
    if odom is None:
        return None
    return {'stamp': odom['stamp'], 'x': odom['position'], 'v': odom['velocity'],
            'q': quaternion_from_rotation(odom['rotation']), 'w': odom['body_rates']}  # fmt: skip


def fly_rotorpy(scenario: Scenario, reference: dict, condition: Condition, seed: int) -> Run:
    """RotorPy's SE3Control flying ``reference`` in RotorPy's Multirotor (aero on unless in
    still air) in the same wind and gusts, with the same settle, rule and metrics."""
    from rotorpy.controllers.quadrotor_control import SE3Control
    from rotorpy.vehicles.multirotor import Multirotor

    params = load_vehicle_params(None)
    radius = vehicle_radius(params)
    world = World(scenario, radius)
    wind, gusts = gusts_for(scenario, condition, seed)
    quad = rotorpy_params(params, HUMMINGBIRD)
    start = np.array([scenario.start[0], scenario.start[1], scenario.altitude], dtype=float)
    state = {'x': start.copy(), 'v': np.zeros(3), 'q': np.array([0.0, 0.0, 0.0, 1.0]),
             'w': np.zeros(3), 'wind': np.array(wind, dtype=float),
             'rotor_speeds': np.full(4, params.hover_rotor_speed)}  # fmt: skip
    vehicle = Multirotor(quad, initial_state=state, aero=condition.aerodynamics)
    control = SE3Control(quad)
    hover = HoverDetector(GoalCriteria().in_gusts(condition.gusts != NO_GUSTS))
    per_step = round(ROTORPY_STEP / PHYSICS_STEP)
    sensor = (
        None if condition.odometry.perfect else OdometrySensor(condition.odometry, ROTORPY_STEP)
    )
    clearance, errors, reached_at, in_settle = math.inf, [], None, False
    truth: dict[int, np.ndarray] = {}
    command = {'cmd_motor_speeds': np.full(4, params.hover_rotor_speed)}
    for k in range(round((SETTLE + MAX_FLIGHT) / ROTORPY_STEP)):
        t = k * ROTORPY_STEP
        truth[k] = state['x'].copy()
        if t >= SETTLE:
            speed = float(np.linalg.norm(state['v']))
            if hover.update(t, state['x'][:2], speed, scenario.goal):
                reached_at = hover.holding_since
                break
        sensed = _sensed(sensor, t, state)
        if sensed is not None:
            # As the project's controller: the reference at the odometry's stamp.
            stamp = sensed.pop('stamp')
            flat = _flat(reference, stamp - SETTLE)
            command = control.update(stamp, sensed, flat)
            if stamp >= SETTLE:
                then = truth[round(stamp / ROTORPY_STEP)]
                errors.append(float(np.linalg.norm(then - flat['x'])))
        if gusts is not None:
            state['wind'] = np.mean(gusts.winds(per_step), axis=0)
        state = vehicle.step(state, command, ROTORPY_STEP)
        world.advance(ROTORPY_STEP)
        clearance = min(clearance, world.nearest(state['x'])[0])
        if clearance < 0.0:
            in_settle = t < SETTLE
            break
    e = np.array(errors) if errors else np.array([math.nan])
    reached = reached_at is not None
    return Run(reached, clearance < 0.0, clearance, float(np.sqrt(np.mean(e**2))),
               float(e.max()), reached_at - SETTLE if reached else None,
               in_settle=in_settle)  # fmt: skip


def _job(args: tuple) -> tuple[int, str, str, Run]:
    index, scenario, name, condition, seed, reference = args
    if name == ROTORPY:
        return index, name, condition.name, fly_rotorpy(scenario, reference, condition, seed)
    controller = next(c for c in CONTROLLERS if c.name == name)
    return index, name, condition.name, fly(scenario, controller, condition, seed)


TARGET = Condition(6.0, 'moderate', 0.03, 0.02)  # the target cell
SENSORS = ((0.01, 0.0), (0.03, 0.0), (0.0, 0.02), (0.0, 0.06), (0.03, 0.02), (0.03, 0.06))


def grid(quick: bool) -> list[Condition]:
    """The air with a perfect sensor, then the sensors in still air and in the worst air.
    The delays are whole odometry periods of 20 ms: 60 ms stands for the issue's 50 ms."""
    if quick:
        still = [Condition(0.0, 'none', 0.03, delay) for delay in (0.02, 0.06)]
        return [Condition(), *still, Condition(6.0), Condition(6.0, 'moderate'), TARGET]
    air = [Condition()] + [
        Condition(wind, gusts) for gusts in ('none', 'light', 'moderate') for wind in (3.0, 6.0)
    ]
    sensed = [Condition(a.wind, a.gusts, n, d) for a in (air[0], air[-1]) for n, d in SENSORS]
    return [*air, Condition(6.0, 'none', 0.03, 0.02), *sensed]


def flown_by(condition: Condition) -> list[str]:
    """The controllers of a condition: the integral and RotorPy in the air with a perfect
    sensor and in the target cell (RotorPy also with a 20 ms delay alone in still air: with
    noise its integrator takes 30-40 s a flight), the others everywhere."""
    sensor = condition.odometry
    names = [c.name for c in CONTROLLERS]
    if not (sensor.perfect or condition == TARGET):
        names.remove('integral')
    delay_alone = sensor.position_noise == 0.0 and sensor.delay == 0.02
    if sensor.perfect or condition == TARGET or (condition.air == 'still air' and delay_alone):
        names.append(ROTORPY)
    return names


def _median(values: list[float]) -> float:
    return statistics.median(values) if values else math.nan


def table(runs: dict, scenarios: list[Scenario], conditions: list[Condition]) -> list[str]:
    """The table: per condition and controller, over the fields."""
    names = [c.name for c in CONTROLLERS] + [ROTORPY]
    n = len(scenarios)
    lines = [
        '| condition | controller | reached | collisions | min clearance (m) | tracking RMSE '
        'median / worst (m) | max error worst (m) | time over still air, median | per field |',
        '| --- | --- | --- | --- | --- | --- | --- | --- | --- |',
    ]
    for condition in conditions:
        for name in names:
            if name not in flown_by(condition):
                continue
            cell = [runs[(i, name, condition.name)] for i in range(n)]
            still = [runs[(i, name, Condition().name)] for i in range(n)]
            ratios = [r.time_to_goal / s.time_to_goal for r, s in zip(cell, still, strict=True)
                      if r.reached and s.reached]  # fmt: skip
            rmse = [r.rmse for r in cell if math.isfinite(r.rmse)]
            lines.append(
                f'| {condition.name} | {name} | {sum(r.reached for r in cell)}/{n} | '
                f'{sum(r.collided for r in cell)} | {min(r.clearance for r in cell):.3f} | '
                f'{_median(rmse):.3f} / {max(rmse, default=math.nan):.3f} | '
                f'{max((r.max_error for r in cell if math.isfinite(r.max_error)), default=math.nan):.3f} | '  # noqa: E501
                f'{_median(ratios):.2f} | {"".join(r.mark for r in cell)} |'
            )
    return lines


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--quick', action='store_true', help='3 fields + the mover, 6 conditions')
    parser.add_argument('--seed', type=int, default=7)
    parser.add_argument('--jobs', type=int, default=2)
    parser.add_argument(
        '--only', nargs='+', metavar='CONDITION',
        help="fly only these conditions of the grid (by name, 'still air, 3 cm, 20 ms'), "
        'and still air',
    )  # fmt: skip
    args = parser.parse_args(argv)
    scenarios = fields(args.seed, args.quick)
    conditions = grid(args.quick)
    if args.only:
        conditions = [c for c in conditions if c.name in args.only or c == Condition()]
    begin = time.perf_counter()
    runs: dict = {}
    with multiprocessing.Pool(args.jobs) as pool:
        # First the paper's PD in still air: its references are what RotorPy flies.
        first = [(i, s, 'pd', Condition(), args.seed, None) for i, s in enumerate(scenarios)]
        for i, name, cond, run in pool.imap_unordered(_job, first):
            runs[(i, name, cond)] = run
        jobs = [
            (i, s, name, c, args.seed, runs[(i, 'pd', 'still air')].reference)
            for c in conditions
            for name in flown_by(c)
            for i, s in enumerate(scenarios)
            if (i, name, c.name) not in runs
        ]
        for i, name, cond, run in pool.imap_unordered(_job, jobs):
            runs[(i, name, cond)] = run
            # Each flight as it lands (a long grid on a busy machine can be read early).
            print(f'# {scenarios[i].name:10s} {cond:32s} {name:12s} {run.mark} '
                  f'rmse {run.rmse:.3f} max {run.max_error:.3f} clear {run.clearance:.3f} '
                  f'time {run.time_to_goal}', flush=True)  # fmt: skip
    print(f'{len(scenarios)} fields ({", ".join(s.name for s in scenarios)}), seed {args.seed}; '
          f'{platform.machine()}, {multiprocessing.cpu_count()} cores, '
          f'{time.perf_counter() - begin:.0f} s wall')  # fmt: skip
    print(
        'per field: R reached, C collided in flight, S collided holding the start, '
        '- neither (in the order of the fields above)'
    )
    print('\n'.join(table(runs, scenarios, conditions)))
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
