"""Moving obstacles: where one will be after some time, as the simulator moves it.

A moving obstacle keeps its velocity and bounces off the walls: the velocity component
towards a wall it reaches is reversed (:meth:`apf_world.world.World.advance`). The
planner's prediction and the controller's reactive layer use :func:`propagate` to carry an
obstacle from the stamp of the message that gave it to the time they need it at.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from apf_world.scenario import Obstacle


def extent(obstacle: Obstacle) -> tuple[np.ndarray, np.ndarray]:
    """The obstacle's bounding box: (lower corner, upper corner)."""
    if obstacle.is_circle:
        return obstacle.center - obstacle.radius, obstacle.center + obstacle.radius
    return obstacle.vertices.min(axis=0), obstacle.vertices.max(axis=0)


def propagate(
    obstacle: Obstacle,
    dt: float,
    field_size: Sequence[float] | None,
    origin: Sequence[float] = (0.0, 0.0),
) -> Obstacle:
    """The obstacle ``dt`` s later at its velocity; with ``field_size`` (the field's
    south-west corner at ``origin``) it bounces off the walls (a crossing is mirrored back
    into the field and the velocity component reversed, once per wall and step: use steps
    short enough not to cross the field twice)."""
    if not obstacle.is_moving or dt == 0.0:
        return obstacle
    velocity = np.array(obstacle.velocity, dtype=float)
    moved = obstacle.translated(velocity * dt)
    if field_size is None:
        return Obstacle(
            moved.name, moved.repulsive_gain, moved.center, moved.radius, moved.vertices, velocity
        )
    lo, hi = extent(moved)
    shift = np.zeros(2)
    for k in range(2):
        low = float(origin[k])
        high = low + float(field_size[k])
        shift[k], velocity[k] = _bounce(float(lo[k]), float(hi[k]), low, high, float(velocity[k]))
    out = moved.translated(shift) if shift.any() else moved
    return Obstacle(out.name, out.repulsive_gain, out.center, out.radius, out.vertices, velocity)


def trajectory(
    obstacle: Obstacle,
    duration: float,
    step: float,
    field_size: Sequence[float] | None,
    origin: Sequence[float] = (0.0, 0.0),
) -> list[Obstacle]:
    """The obstacle at times 0, step, 2 step, ... up to ``duration`` (bouncing)."""
    n = max(1, int(np.ceil(duration / step - 1e-9)))
    out = [obstacle]
    for _ in range(n):
        out.append(propagate(out[-1], step, field_size, origin))
    return out


def circle_centers(
    obstacle: Obstacle,
    duration: float,
    step: float,
    field_size: Sequence[float] | None,
    origin: Sequence[float] = (0.0, 0.0),
) -> np.ndarray:
    """The centres (n + 1, 2) of :func:`trajectory` for a circle obstacle, the same
    numbers to the bit (the same operations, on floats, in the same order), without an
    Obstacle per step: what the planner's conflict check sweeps every moving vehicle with."""
    n = max(1, int(np.ceil(duration / step - 1e-9)))
    out = np.empty((n + 1, 2))
    out[0] = obstacle.center
    x, y = (float(c) for c in obstacle.center)
    vx, vy = (float(v) for v in obstacle.velocity)
    r = float(obstacle.radius)
    bounds = None
    if field_size is not None:
        lows = (float(origin[0]), float(origin[1]))
        bounds = (lows, (lows[0] + float(field_size[0]), lows[1] + float(field_size[1])))
    moving = obstacle.is_moving
    for k in range(1, n + 1):
        if moving and step != 0.0:
            x, y = x + vx * step, y + vy * step
            if bounds is not None:
                (low_x, low_y), (high_x, high_y) = bounds
                sx, vx = _bounce(x - r, x + r, low_x, high_x, vx)
                sy, vy = _bounce(y - r, y + r, low_y, high_y, vy)
                if sx or sy:
                    x, y = x + sx, y + sy
            moving = vx != 0.0 or vy != 0.0 or vx != vx or vy != vy  # NaN moves, as there
        out[k] = x, y
    return out


def _bounce(lo: float, hi: float, low: float, high: float, v: float) -> tuple[float, float]:
    """Along one axis, an extent ``lo``..``hi`` moving at ``v`` in a field ``low``..``high``:
    (the shift that mirrors a crossing back into the field, the velocity after it)."""
    if lo < low and v < 0.0:
        return -2.0 * (lo - low), -v
    if hi > high and v > 0.0:
        return -2.0 * (hi - high), -v
    return 0.0, v
