"""The hover-at-goal rule shared by the mission judge and the bag analysis: in as many
dimensions as the goal has, measured between sample stamps."""

import math

import pytest

from apf_common.contracts.hover import GoalCriteria, HoverDetector


def test_a_two_dimensional_goal_ignores_the_altitude():
    detector = HoverDetector(GoalCriteria(tolerance=0.2, hold_speed=0.1, hold_time=1.0))
    # 3 m above the goal (x, y): close horizontally, which is all a 2-D goal asks.
    assert not detector.update(0.0, (5.1, 3.0, 4.0), 0.05, (5.0, 3.0))
    assert detector.update(1.0, (5.1, 3.0, 4.0), 0.05, (5.0, 3.0))
    # The same samples against the 3-D goal are 3 m off: never.
    detector = HoverDetector(GoalCriteria(tolerance=0.2, hold_speed=0.1, hold_time=1.0))
    assert not detector.update(0.0, (5.1, 3.0, 4.0), 0.05, (5.0, 3.0, 1.0))
    assert not detector.update(1.0, (5.1, 3.0, 4.0), 0.05, (5.0, 3.0, 1.0))


def test_the_hold_restarts_on_a_fast_sample_and_counts_stamps():
    detector = HoverDetector(GoalCriteria(tolerance=0.2, hold_speed=0.1, hold_time=1.0))
    assert not detector.update(0.0, (5.0, 3.0), 0.0, (5.0, 3.0))
    assert not detector.update(0.5, (5.0, 3.0), 0.2, (5.0, 3.0))  # too fast
    assert not detector.update(0.6, (5.0, 3.0), 0.0, (5.0, 3.0))
    assert detector.holding_since == pytest.approx(0.6)
    assert not detector.update(1.5, (5.0, 3.0), 0.0, (5.0, 3.0))
    assert detector.update(1.6, (5.0, 3.0), 0.0, (5.0, 3.0))


def gusty_hover(detector: HoverDetector, seconds: float, drift: float = 0.0) -> float | None:
    """Samples at 50 Hz of a vehicle jittering 8 cm about the goal at 0.4 m/s (a gusty
    hover: never slower than 0.1 m/s), drifting at ``drift`` m/s; the stamp reached."""
    for k in range(round(seconds / 0.02)):
        t = 0.02 * k
        x = 0.08 * math.sin(5.0 * t) + drift * t
        if detector.update(t, (x, 0.0, 1.0), 0.4, (0.0, 0.0, 1.0)):
            return t
    return None


def test_in_gusts_the_mean_speed_over_the_hold_is_judged():
    still = GoalCriteria()
    gusty = still.in_gusts(True)
    assert gusty.averaged and not still.averaged and still.in_gusts(False) == still
    # Jittering in place: never reached by each sample's speed, reached by the mean's.
    assert gusty_hover(HoverDetector(still), 10.0) is None
    reached = gusty_hover(HoverDetector(gusty), 10.0)
    assert reached is not None and 1.0 <= reached < 1.5
    # Drifting through the tolerance at 0.2 m/s: the mean speed is too high all along.
    assert gusty_hover(HoverDetector(gusty), 2.5, drift=0.2) is None


def test_in_gusts_the_hold_restarts_outside_the_tolerance_and_counts_stamps():
    detector = HoverDetector(GoalCriteria(tolerance=0.2, hold_speed=0.1).in_gusts(True))
    goal = (0.0, 0.0)
    assert not detector.update(0.0, (0.1, 0.0), 5.0, goal)  # fast but inside: holds
    assert not detector.update(0.5, (0.3, 0.0), 0.0, goal)  # outside: restarts
    assert not detector.update(0.6, (0.0, 0.0), 0.0, goal)
    assert detector.holding_since == pytest.approx(0.6)
    assert not detector.update(1.5, (0.05, 0.0), 0.0, goal)
    assert detector.update(1.6, (0.05, 0.0), 0.0, goal)  # 5 cm in 1 s: 0.05 m/s
    # Sparse samples: the displacement over the time between them.
    detector = HoverDetector(GoalCriteria(tolerance=0.2, hold_speed=0.1).in_gusts(True))
    assert not detector.update(0.0, (-0.1, 0.0), 0.0, goal)
    assert not detector.update(1.0, (0.05, 0.0), 0.0, goal)  # 0.15 m in 1 s: too fast
    assert detector.update(2.0, (0.09, 0.0), 0.0, goal)  # 0.04 m in the last 1 s
    assert detector.holding_since == 0.0
