"""How late the odometry may be for a controller setting: a vehicle holding (0, 0, 1) in
still air on noisy odometry with a given delay, measurement rate and odometry period
(docs/controller.md, 'The gust set needs a prompt sensor').

Each case holds for ``--duration`` s through the cores in lockstep (the simulator at 1 ms
RK4, the odometry sensor of ``quad_sim.odometry_sensor`` at the case's period, the
controller answering each odometry message) and reports the largest distance of the true
position from the hold point; a hold that leaves 1 m counts as diverged. A case is
``period:delay`` or ``period:delay:rate`` (s, s, Hz; rate 0: every period); the lag is the
delay plus the measurement period.

    .venv/bin/python bench/bench_gust_lag.py [--controllers gust stiff] [--noise 0.03]
        [--cases 0.02:0.02 0.02:0.04 0.02:0:25 ...]
"""

from __future__ import annotations

import argparse
import math
import multiprocessing
import time

import numpy as np
from bench_gust_hold import named
from bench_realism import PHYSICS_STEP, SENSOR_SEED

from apf_world.odometry import OdometrySettings
from quad_controller.flight import FlightController
from quad_controller.lockstep import LockstepSettings, LockstepSystem, LockstepVehicle
from quad_controller.trajectory import TrajectoryLimits
from quad_model.vehicle import load_vehicle_params
from quad_sim.aerodynamics import vehicle_dynamics
from quad_sim.dynamics import QuadState
from quad_sim.odometry_sensor import OdometrySensor
from quad_sim.simulation import Simulation

HOLD_AT = (0.0, 0.0, 1.0)
DIVERGED = 1.0  # m from the hold point
CASES = ('0.02:0:0', '0.02:0.02:0', '0.02:0.04:0', '0.02:0.06:0', '0.02:0.08:0',
         '0.02:0:25', '0.02:0.02:25', '0.01:0.03:0', '0.01:0.04:0', '0.01:0.03:50',
         '0.005:0.035:0', '0.005:0.04:0')  # fmt: skip


def hold(
    name: str, period: float, delay: float, rate: float, noise: float, duration: float
) -> float:
    """The largest error (m) of a hold (the module's docstring); inf when it diverged."""
    params = load_vehicle_params(None)
    flight = FlightController(params, TrajectoryLimits(), named(name).core(params))
    sim = Simulation(
        vehicle_dynamics(params, False, (0.0, 0.0, 0.0)), None,
        QuadState.hover(HOLD_AT, params), PHYSICS_STEP,
    )  # fmt: skip
    settings = OdometrySettings(
        position_noise=noise, velocity_noise=noise * 5.0 / 3.0, attitude_noise=noise / 3.0,
        delay=delay, rate=rate, seed=SENSOR_SEED,
    )  # fmt: skip
    vehicle = LockstepVehicle('vehicle', flight, sim, sensor=OdometrySensor(settings, period))
    system = LockstepSystem([vehicle], LockstepSettings(period, PHYSICS_STEP))
    worst = 0.0
    for _ in range(round(duration / period)):
        error = float(np.linalg.norm(system.step()[0].state.position - HOLD_AT))
        if not math.isfinite(error) or error > DIVERGED:
            return math.inf
        worst = max(worst, error)
    return worst


def _job(args: tuple) -> tuple[tuple, float]:
    return args, hold(*args)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--controllers', nargs='+', default=['gust'])
    parser.add_argument('--cases', nargs='+', default=list(CASES))
    parser.add_argument('--noise', type=float, default=0.03)
    parser.add_argument('--duration', type=float, default=15.0)
    parser.add_argument('--jobs', type=int, default=2)
    args = parser.parse_args(argv)
    jobs = []
    for name in args.controllers:
        for case in args.cases:
            period, delay, *rate = (float(v) for v in case.split(':'))
            jobs.append((name, period, delay, rate[0] if rate else 0.0, args.noise, args.duration))
    begin = time.perf_counter()
    with multiprocessing.Pool(args.jobs) as pool:
        results = pool.map(_job, jobs)
    print(f'still air, {100 * args.noise:g} cm of noise, hold {args.duration:g} s; '
          f'{time.perf_counter() - begin:.0f} s wall')  # fmt: skip
    print('| controller | odometry period (s) | delay (s) | rate (Hz) | lag (s) | max error (m) |')
    print('| --- | --- | --- | --- | --- | --- |')
    for (name, period, delay, rate, _, _), worst in results:
        lag = delay + (1.0 / rate if rate else period)
        shown = 'diverged' if math.isinf(worst) else f'{worst:.3f}'
        print(f'| {name} | {period:g} | {delay:g} | {rate:g} | {lag:g} | {shown} |')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
