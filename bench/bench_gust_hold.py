"""What limits the tracking in gusts: a vehicle holding a point in the realism bench's
target air, measured per axis (docs/controller.md, 'What limits the tracking in gusts').

The vehicle hovers at (0, 0, 1) through the cores in lockstep (the controller core at
50 Hz, the simulator at 1 ms RK4 with the aerodynamics, the steady wind, the seeded Dryden
gusts of ``quad_sim.gusts`` and the odometry sensor of ``quad_sim.odometry_sensor``), the
wind ramped up over ``RAMP`` s as in ``bench_realism.py``; after ``SETTLE`` s the hold is
measured for ``HOLD`` s against the truth at the time the odometry answered was measured.
Per controller of ``bench_realism.CONTROLLERS`` (or ``--controllers``) and seed: the
RMSE per axis (along the wind, across it, vertical), how often the disturbance estimate
sits at its ``limit`` on an axis, how often the horizontal command is cut by the tilt
limit, how often a rotor is at its speed limit, the estimate's error against the true
disturbance acceleration (the vehicle's acceleration less what its thrust and gravity give),
how often the vehicle is slower than the goal rule's 0.1 m/s, and when the goal rule of
still air and that of gusts (``GoalCriteria.in_gusts``) first count the hold as reached
(s after the settle; nan: never).

    .venv/bin/python bench/bench_gust_hold.py [--air 6,moderate] [--noise 0.03]
        [--delay 0.02] [--seeds 7 8 9] [--controllers stiff gust]
"""

from __future__ import annotations

import argparse
import math
import multiprocessing
import time

import numpy as np
from bench_realism import (
    CONTROL_PERIOD,
    CONTROLLERS,
    LOCKSTEP,
    PHYSICS_STEP,
    RAMP,
    SETTLE,
    Condition,
    Controller,
    RampedWind,
)

from apf_common.contracts.hover import GoalCriteria, HoverDetector
from quad_controller.flight import FlightController
from quad_controller.lockstep import LockstepSettings, LockstepSystem, LockstepVehicle
from quad_controller.trajectory import TrajectoryLimits
from quad_model.vehicle import load_vehicle_params
from quad_sim.aerodynamics import vehicle_dynamics
from quad_sim.dynamics import QuadState
from quad_sim.gusts import gusty_wind
from quad_sim.simulation import Simulation

HOLD = 60.0  # s measured after the settle
ALTITUDE = 1.0  # m, the missions'
HOLD_AT = (0.0, 0.0, ALTITUDE)


def hold(name: str, condition: Condition, seed: int) -> dict[str, float]:
    """One hold (see the module's docstring): its per-axis RMSE and saturation shares."""
    params = load_vehicle_params(None)
    controller = named(name)
    core = controller.core(params)
    flight = FlightController(params, TrajectoryLimits(), core)
    wind = (condition.wind, 0.0, 0.0)
    gusts = RampedWind(wind, gusty_wind(condition.gusts, seed, ALTITUDE, wind, PHYSICS_STEP))
    dynamics = vehicle_dynamics(params, True, wind)
    start = QuadState.hover(HOLD_AT, params)
    sim = Simulation(dynamics, None, start, PHYSICS_STEP, gusts=gusts)
    vehicle = LockstepVehicle('vehicle', flight, sim, sensor=condition.sensor())
    system = LockstepSystem([vehicle], LockstepSettings(**LOCKSTEP))
    g = params.gravity
    tilt_cap = g * math.tan(controller.max_tilt)
    limit = core.disturbance.settings.limit
    truth: dict[int, np.ndarray] = {}
    errors, at_limit, tilted, rotor, estimate_error, largest = [], [], [], [], [], 0.0
    previous = None
    # The goal rules on the hold: still air's (each sample's speed) and the gusts' (mean).
    rules = {'still_rule': HoverDetector(GoalCriteria()),
             'gust_rule': HoverDetector(GoalCriteria().in_gusts(True))}  # fmt: skip
    reached: dict[str, float] = {name: math.nan for name in rules}
    slow = []
    for k in range(round((SETTLE + HOLD) / CONTROL_PERIOD)):
        record = system.step()[0]
        state = record.state
        truth[k] = state.position.copy()
        if previous is not None:
            # The true disturbance: the acceleration less the true thrust's and gravity's.
            acceleration = (state.velocity - previous[0]) / CONTROL_PERIOD
            thrust = previous[1] / params.mass * previous[2][:, 2]
            thrust[2] -= g
            estimate_error.append(acceleration - thrust - previous[3])
        previous = None
        result = record.result
        if result is None or k * CONTROL_PERIOD < SETTLE:
            continue
        t = k * CONTROL_PERIOD - SETTLE
        speed = float(np.linalg.norm(state.velocity))
        slow.append(speed <= GoalCriteria().hold_speed)
        for name, rule in rules.items():
            if math.isnan(reached[name]) and rule.update(t, state.position, speed, HOLD_AT):
                reached[name] = t
        out = result.output
        then = truth.get(round(record.odometry_stamp / CONTROL_PERIOD))
        if then is not None:
            errors.append(then - record.reference.position)
        estimate = -out.disturbance
        at_limit.append(np.abs(estimate) >= limit - 1e-9)
        tilted.append(math.hypot(*out.acceleration_cmd[:2]) >= tilt_cap - 1e-9)
        speeds = out.rotor_speeds
        rotor.append(bool(np.any(speeds >= params.rotor_speed_max - 1e-6)
                          or np.any(speeds <= params.rotor_speed_min + 1e-6)))  # fmt: skip
        largest = max(largest, float(np.linalg.norm(estimate[:2])))
        true_speeds = state.rotor_speeds
        applied = params.thrust_coefficient * float(np.sum(true_speeds * true_speeds))
        previous = (state.velocity.copy(), applied, state.rotation.copy(), estimate.copy())
    e = np.array(errors)
    rmse = np.sqrt(np.mean(e**2, axis=0))
    d = np.array(estimate_error)
    return {
        'rmse': float(np.sqrt(np.mean(np.sum(e**2, axis=1)))),
        'along': float(rmse[0]), 'across': float(rmse[1]), 'vertical': float(rmse[2]),
        'max': float(np.max(np.linalg.norm(e, axis=1))),
        'at_limit': float(np.mean(np.any(at_limit, axis=1))),
        'tilt_cut': float(np.mean(tilted)), 'rotor_limit': float(np.mean(rotor)),
        'estimate_error': float(np.sqrt(np.mean(np.sum(d**2, axis=1)))),
        'largest_estimate': largest, 'slow': float(np.mean(slow)), **reached,
    }  # fmt: skip


def named(name: str) -> Controller:
    """A controller of ``bench_realism.CONTROLLERS`` by name, or one written
    ``observer:kp,kd,attitude_bandwidth,max_tilt,limit,observer_bandwidth[,motor_pole]``."""
    if ':' not in name:
        return next(c for c in CONTROLLERS if c.name == name)
    rejection, values = name.split(':')
    kp, kd, bandwidth, tilt, limit, w_o, *pole = (float(v) for v in values.split(','))
    return Controller(name, rejection, kp, kd, bandwidth, tilt, limit, w_o, *pole)


def _job(args: tuple) -> tuple[str, int, dict[str, float]]:
    name, condition, seed = args
    return name, seed, hold(name, condition, seed)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--air', default='6,moderate', help='steady m/s,gust level')
    parser.add_argument('--noise', type=float, default=0.03)
    parser.add_argument('--delay', type=float, default=0.02)
    parser.add_argument('--seeds', type=int, nargs='+', default=[7, 8, 9])
    parser.add_argument('--controllers', nargs='+', default=[c.name for c in CONTROLLERS])
    parser.add_argument('--jobs', type=int, default=2)
    args = parser.parse_args(argv)
    speed, level = args.air.split(',')
    condition = Condition(float(speed), level, args.noise, args.delay)
    begin = time.perf_counter()
    jobs = [(n, condition, s) for n in args.controllers for s in args.seeds]
    with multiprocessing.Pool(args.jobs) as pool:
        results = pool.map(_job, jobs)
    print(f'{condition.name}, hold {HOLD:g} s after {SETTLE:g} s (ramp {RAMP:g} s), seeds '
          f'{args.seeds}; {time.perf_counter() - begin:.0f} s wall')  # fmt: skip
    keys = ('rmse', 'along', 'across', 'vertical', 'max', 'at_limit', 'tilt_cut',
            'rotor_limit', 'estimate_error', 'largest_estimate', 'slow', 'still_rule',
            'gust_rule')  # fmt: skip
    print('| controller | seed | ' + ' | '.join(keys) + ' |')
    print('| --- ' * (len(keys) + 2) + '|')
    for name, seed, r in results:
        print(f'| {name} | {seed} | ' + ' | '.join(f'{r[k]:.3f}' for k in keys) + ' |')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
