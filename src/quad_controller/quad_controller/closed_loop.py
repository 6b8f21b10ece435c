"""Closed-loop runs of the controller core with a plant's dynamics core, no ROS.

Used by the tests and bench/bench_controller.py with the simulator's dynamics
(``quad_sim.dynamics``, passed in: the controller does not import the simulator), in the
same lockstep as the nodes (odometry every ``control_period``, the command held over it,
``physics_step`` RK4).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from quad_controller.flight import FlightController
from quad_model.vehicle import VehicleParams


class PlantState(Protocol):
    """What the loop reads of the vehicle's state (``quad_sim.dynamics.QuadState``)."""

    position: np.ndarray
    velocity: np.ndarray
    rotation: np.ndarray
    body_rates: np.ndarray

    @property
    def euler(self) -> tuple[float, float, float]: ...


class Plant(Protocol):
    """A dynamics core (``quad_sim.dynamics.QuadrotorDynamics``)."""

    params: VehicleParams

    def step(
        self, state: PlantState, rotor_speed_cmd: Sequence[float], dt: float, steps: int = 1
    ) -> PlantState: ...


@dataclass
class FlightLog:
    """One row per control step: time (s), state, reference, command, mode."""

    time: np.ndarray
    position: np.ndarray
    velocity: np.ndarray
    euler: np.ndarray  # roll, pitch, yaw (rad)
    reference: np.ndarray  # reference position
    reference_yaw: np.ndarray
    rotor_speeds: np.ndarray  # commanded
    modes: list[str]

    @property
    def tracking_error(self) -> np.ndarray:
        """Distance from the vehicle to the reference at each step (m)."""
        return np.linalg.norm(self.position - self.reference, axis=1)

    def rmse(self) -> float:
        return float(np.sqrt(np.mean(self.tracking_error**2)))


def fly(
    flight: FlightController,
    dynamics: Plant,
    state: PlantState,
    duration: float,
    *,
    start_time: float = 0.0,
    control_period: float = 0.01,
    physics_step: float = 0.001,
    corrupt=None,
) -> tuple[PlantState, FlightLog]:
    """Fly ``duration`` s from ``state``; ``corrupt(t, odom) -> odom or None`` may alter
    or drop the odometry (a dict with stamp, position, velocity, rotation, body_rates)
    before the controller sees it (None: dropped, the stale check runs instead)."""
    steps = round(duration / control_period)
    sub = max(1, round(control_period / physics_step))
    h = control_period / sub
    rows: dict[str, list] = {k: [] for k in ('t', 'p', 'v', 'e', 'r', 'ry', 'w', 'm')}
    command = np.full(4, dynamics.params.hover_rotor_speed)
    for k in range(steps):
        t = start_time + k * control_period
        odom = {
            'stamp': t,
            'position': state.position.copy(),
            'velocity': state.velocity.copy(),
            'rotation': state.rotation.copy(),
            'body_rates': state.body_rates.copy(),
        }
        if corrupt is not None:
            odom = corrupt(t, odom)
        if odom is None:
            result = flight.on_timer(t)
        else:
            result = flight.on_odometry(
                t, odom['stamp'], odom['position'], odom['velocity'], odom['rotation'],
                odom['body_rates'],
            )  # fmt: skip
        if result is not None:
            command = result.rotor_speeds
            ref, mode = result.reference, result.mode
        else:
            ref, mode = flight.reference(t), 'none'
        rows['t'].append(t)
        rows['p'].append(state.position.copy())
        rows['v'].append(state.velocity.copy())
        rows['e'].append(state.euler)
        rows['r'].append(ref.position.copy())
        rows['ry'].append(ref.yaw)
        rows['w'].append(np.array(command, dtype=float))
        rows['m'].append(mode)
        state = dynamics.step(state, command, h, sub)
    log = FlightLog(
        np.array(rows['t']), np.array(rows['p']), np.array(rows['v']), np.array(rows['e']),
        np.array(rows['r']), np.array(rows['ry']), np.array(rows['w']), rows['m'],
    )  # fmt: skip
    return state, log
