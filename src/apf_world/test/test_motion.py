"""circle_centers gives the centres trajectory() gives a circle, to the bit: in a field and
without one, bouncing off every wall, at rest (a vehicle at rest moves once, as there),
with NaN, infinite and -0.0 values."""

import numpy as np

from apf_world.motion import circle_centers, trajectory
from apf_world.scenario import Obstacle


def test_circle_centres_are_the_tracks_to_the_bit():
    rng = np.random.default_rng(0)
    for i in range(1500):
        center, velocity = rng.uniform(-1.0, 11.0, 2), rng.uniform(-4.0, 4.0, 2)
        if i % 7 == 0:
            velocity[0] = 0.0
        if i % 11 == 0:
            velocity[:] = 0.0
        if i % 13 == 0:
            center[0] = -0.0
        if i % 17 == 0:
            velocity[1] = np.nan
        if i % 19 == 0:
            velocity[0] = np.inf
        circle = Obstacle('c', 0.0, center=center, radius=float(rng.uniform(0.1, 1.0)),
                          velocity=velocity, vehicle=bool(i % 2))  # fmt: skip
        for field in ([10.0, 8.0], None):
            duration = float(rng.uniform(0.01, 4.0))
            track = trajectory(circle, duration, 0.05, field, (0.5, -0.5))
            got = circle_centers(circle, duration, 0.05, field, (0.5, -0.5))
            assert got.tobytes() == np.array([at.center for at in track]).tobytes(), i


def test_a_bounce_is_in_the_centres():
    circle = Obstacle('c', 0.0, center=np.array([9.5, 4.0]), radius=0.5,
                      velocity=np.array([1.0, 0.0]))  # fmt: skip
    got = circle_centers(circle, 1.0, 0.1, [10.0, 8.0])
    assert got[:, 0].max() <= 9.5 and got[-1, 0] < got[1, 0]  # it turned back at the wall
