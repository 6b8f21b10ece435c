"""Controller: tracking on the paper scenario's path, and the cost of one control step.

Run: .venv/bin/python bench/bench_controller.py [--repeats N]

1. Tracking: the planner's path for the paper scenario (apf_planner.planner.plan on the
   embedded scenario, at its altitude; a fixed polyline if the planner is not importable),
   the trajectory designed with the default limits, flown in closed loop with the
   simulator's dynamics core (quad_sim.dynamics, 1 ms RK4, control at 100 Hz, no ROS) at
   the default gains (Table II kp = kd = 1; attitude poles 6 rad/s, damping 0.7). Tracking
   error = distance from the vehicle to the reference at each control step. Two ablations
   show what the two additions to the paper's laws buy (docs/deviations.md, 'Controller').
2. Step time: FlightController.on_odometry (reference sample + eqs. 10-12 + mixer) against
   two baselines measured here: the bare eq. 11 arithmetic in numpy, and the simulator's
   cost of one control period (10 RK4 steps), which the controller runs beside.
3. The reactive layer (docs/controller.md, 'The reactive layer', 'The escape check'):
   quad_controller.reactive.evade cruising at 1 m/s with no mover within reach, with
   four movers within reach of a plan that stays clear of them, and with one that the
   plan meets (the escape check flies its fan of commands forward), against the
   controller step above.
4. Plans from the graph (docs/controller.md, 'Plans from the graph'): the cost of the
   checks on the paper's plan and on 100,000 waypoints in its field, of designing a
   plan at the default length limit (1000 m), and the time and peak memory of refusing
   the design of a plan to (1e9, 1e9).
"""

from __future__ import annotations

import argparse
import itertools
import os
import platform
import time
import tracemalloc

import numpy as np

from apf_common.argtypes import positive_int
from apf_world.scenario import Obstacle
from quad_controller.closed_loop import fly
from quad_controller.control import NestedPDController
from quad_controller.flight import FlightController
from quad_controller.plan_check import KnownWorld, PlanLimits, checked_waypoints
from quad_controller.reactive import EvasionSettings, evade
from quad_controller.trajectory import (
    ReferencePoint,
    TrajectoryError,
    TrajectoryLimits,
    design_trajectory,
)
from quad_model.vehicle import VehicleParams, vehicle_radius
from quad_sim.dynamics import QuadrotorDynamics

FALLBACK = np.array([[1.0, 1.0], [4.0, 1.5], [7.0, 2.0], [10.0, 4.6], [13.0, 5.0]])


def paper_path() -> tuple[np.ndarray, str]:
    try:
        from apf_planner.planner import plan
        from apf_world.scenario import load_scenario
    except ImportError:
        return np.column_stack([FALLBACK, np.ones(len(FALLBACK))]), 'fixed polyline (fallback)'
    scenario = load_scenario(None)
    result = plan(scenario)
    points = np.asarray(result.waypoints, dtype=float)
    z = np.full(len(points), float(scenario.altitude))
    source = (
        f'apf_planner, paper scenario ({result.method}, {len(points)} waypoints, '
        f'{result.path_length_m:.2f} m, reached={result.reached})'
    )
    return np.column_stack([points, z]), source


def distance_to_polyline(points: np.ndarray, polyline: np.ndarray) -> np.ndarray:
    best = np.full(len(points), np.inf)
    for a, b in itertools.pairwise(polyline):
        d = b - a
        w = np.clip((points - a) @ d / max(d @ d, 1e-12), 0.0, 1.0)
        best = np.minimum(best, np.linalg.norm(points - (a + np.outer(w, d)), axis=1))
    return best


def track(params: VehicleParams, path: np.ndarray, **controller_kwargs) -> dict:
    controller = NestedPDController(params, **controller_kwargs)
    flight = FlightController(params, TrajectoryLimits(), controller)
    dynamics = QuadrotorDynamics(params)
    flight.set_plan(path, 0.0)
    duration = design_trajectory(path).duration
    wall = time.perf_counter()
    state, log = fly(flight, dynamics, dynamics.hover_state(path[0]), duration + 5.0)
    wall = time.perf_counter() - wall
    error = log.tracking_error
    off_path = distance_to_polyline(log.position, path)
    return {
        'rmse': float(np.sqrt(np.mean(error**2))),
        'max': float(error.max()),
        'off_path_max': float(off_path.max()),
        'goal_error': float(np.linalg.norm(state.position - path[-1])),
        'trajectory_s': duration,
        'wall_s': wall,
    }


def time_per_call(fn, repeats: int) -> float:
    fn()
    best = np.inf
    for _ in range(3):
        t0 = time.perf_counter()
        for _ in range(repeats):
            fn()
        best = min(best, (time.perf_counter() - t0) / repeats)
    return best


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--repeats', type=positive_int, default=2000, help='calls per timing run')
    args = parser.parse_args(argv)
    params = VehicleParams()
    path, source = paper_path()
    print(f'machine: {platform.machine()}, {os.cpu_count()} cores, '
          f'{platform.python_implementation()} {platform.python_version()}')  # fmt: skip
    print(f'path: {source}')
    print('limits: max_speed 1 m/s, max_acceleration 1 m/s^2, max_jerk 5 m/s^3, '
          'corner_tolerance 0.1 m; gains Table II (kp = kd = 1)\n')  # fmt: skip

    rows = [
        ('default (this project)', {}),
        ('without p_des/q_des feed-forward', {'rate_feedforward': False}),
        ('without tilt compensation', {'tilt_compensation': False}),
    ]
    print(f'{"tracking, paper path":36} {"RMSE m":>8} {"max m":>8} {"off-path m":>10} '
          f'{"goal m":>8} {"traj s":>7}')  # fmt: skip
    for name, kwargs in rows:
        r = track(params, path, **kwargs)
        print(f'{name:36} {r["rmse"]:8.4f} {r["max"]:8.4f} {r["off_path_max"]:10.4f} '
              f'{r["goal_error"]:8.4f} {r["trajectory_s"]:7.2f}')  # fmt: skip

    # Step time: one odometry message through the whole core, mid-trajectory.
    flight = FlightController(params)
    dynamics = QuadrotorDynamics(params)
    state = dynamics.hover_state(path[0])
    flight.set_plan(path, 0.0)
    flight.on_odometry(0.0, 0.0, state.position, state.velocity, state.rotation,
                       state.body_rates)  # fmt: skip
    t_mid = 0.5 * flight.trajectory.duration
    ref = flight.trajectory.sample(t_mid)
    pos, vel, rot, rates = ref.position + 0.01, ref.velocity, state.rotation, state.body_rates

    def controller_step() -> None:
        flight.on_odometry(t_mid, t_mid, pos, vel, rot, rates)

    kp, kd = np.ones(3), np.ones(3)

    def bare_pd() -> None:
        _ = ref.acceleration + kd * (ref.velocity - vel) + kp * (ref.position - pos)

    command = np.full(4, params.hover_rotor_speed)

    def sim_period() -> None:
        dynamics.step(state, command, 0.001, 10)

    t_ctrl = time_per_call(controller_step, args.repeats)
    t_pd = time_per_call(bare_pd, args.repeats)
    t_sim = time_per_call(sim_period, max(1, args.repeats // 10))
    t_design = time_per_call(lambda: design_trajectory(path), 5)
    t_replan = time_per_call(lambda: flight.trajectory.replanned(path[10:], t_mid), 5)
    print(f'\n{"step time":44} {"us/call":>9} {"ratio":>7}')
    print(f'{"controller step (on_odometry)":44} {t_ctrl * 1e6:9.1f} {1.0:7.2f}')
    print(f'{"baseline: bare eq. 11 in numpy":44} {t_pd * 1e6:9.1f} {t_pd / t_ctrl:7.2f}')
    print(f'{"baseline: sim, one 10 ms period (10 RK4)":44} {t_sim * 1e6:9.1f} '
          f'{t_sim / t_ctrl:7.2f}')  # fmt: skip
    print(f'{"trajectory design, paper path":44} {t_design * 1e6:9.0f} {t_design / t_ctrl:7.0f}')
    print(f'{"replan mid-flight, paper path":44} {t_replan * 1e6:9.0f} {t_replan / t_ctrl:7.0f}')
    print(f'\ncontrol budget at 100 Hz: {t_ctrl / 0.01 * 100:.2f} % of a core')
    reactive_steps(args.repeats, t_ctrl)
    plan_checks(params, path)
    return 0


def reactive_steps(repeats: int, t_ctrl: float) -> None:
    settings = EvasionSettings(field_size=(14.0, 8.0))
    x, v = np.array([5.0, 4.0, 1.0]), np.array([1.0, 0.0, 0.0])
    planned = ReferencePoint(0.0, x.copy(), v.copy(), np.zeros(3), 0.0)

    def movers(y0: float) -> list[Obstacle]:
        return [
            Obstacle(
                f'mover_{i}',
                1.0,
                center=np.array([7.0 + 0.3 * i, y0 - 0.2 * i]),
                radius=0.3,
                velocity=np.array([0.0, 0.6]),
            )
            for i in range(4)
        ]

    def straight_on(times: np.ndarray) -> np.ndarray:
        return x[:2] + np.outer(times, v[:2])

    cases = (
        ('no mover within reach', [], None),
        ('4 movers within reach, plan clear', movers(6.5), straight_on),
        ('4 movers, the plan meets one: escape', movers(3.0), straight_on),
    )
    print(f'\n{"reactive layer step (evade)":44} {"us/call":>9} {"ratio":>7}')
    for name, obstacles, path in cases:
        out = evade(settings, planned, x, v, obstacles, planned_path=path)

        def step(o: list[Obstacle] = obstacles, p=path) -> None:
            evade(settings, planned, x, v, o, planned_path=p)

        t = time_per_call(step, max(1, repeats // 10))
        note = ' (escaped)' if out.escaped else ''
        print(f'{name + note:44} {t * 1e6:9.1f} {t / t_ctrl:7.2f}')


def plan_checks(params: VehicleParams, path: np.ndarray) -> None:
    from apf_world.scenario import paper_scenario

    world = KnownWorld(paper_scenario(), vehicle_radius(params))
    limits = PlanLimits()
    n = limits.max_waypoints  # a straight line along the field, clear of everything
    many = np.column_stack([np.linspace(0.5, 13.5, n), np.full(n, 1.2), np.ones(n)])
    far = np.array([[0.0, 0.0, 1.0], [1e9, 1e9, 1.0]])
    long = np.column_stack([np.linspace(0.0, limits.max_length, 20001), np.zeros((20001, 2))])

    def refuse_far() -> None:
        try:
            design_trajectory(far)
        except TrajectoryError:
            return
        raise AssertionError('the design of a 1.4e9 m path was not refused')

    t_paper = time_per_call(lambda: world.check(checked_waypoints(path, limits)), 20)
    t_many = time_per_call(lambda: world.check(checked_waypoints(many, limits)), 3)
    t_long = time_per_call(lambda: design_trajectory(long), 3)
    t_far = time_per_call(refuse_far, 20)
    tracemalloc.start()
    refuse_far()
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    print(f'\n{"plans from the graph":44} {"ms/call":>9}')
    print(f'{f"checks, paper plan ({len(path)} waypoints)":44} {t_paper * 1e3:9.2f}')
    print(f'{f"checks, {n} waypoints":44} {t_many * 1e3:9.1f}')
    print(f'{f"design, a {limits.max_length:g} m plan":44} {t_long * 1e3:9.0f}')
    print(f'{"design refused, a plan to (1e9, 1e9)":44} {t_far * 1e3:9.2f}   '
          f'(peak {peak / 1e3:.0f} kB)')  # fmt: skip


if __name__ == '__main__':
    raise SystemExit(main())
