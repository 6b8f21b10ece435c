"""The gust set's guard against late odometry, beyond the paper (docs/controller.md, 'The
gust set needs a prompt sensor').

The gust set's attitude loop holds only while the odometry's delay plus its measurement
period is within a bound; a scenario that says its sensor is later is refused, but the
controller cannot know the delay of the odometry it is given in advance. It measures it:
per message, the lag is the message's age (now - stamp) plus the interval since the
previous message's stamp (the measurement period, a lost message's gap included). When
every message for ``patience`` s has been later than ``bound``, :class:`LateOdometry`
says so once, and the flight controller hands its loops to the fallback controller for the
rest of the flight (a set that diverged on this sensor is not taken back).
"""

from __future__ import annotations

from apf_world.flight_settings import STAMP_RESOLUTION
from quad_controller.control import NestedPDController
from quad_controller.disturbance import MAX_GAP

# s of late messages on end before the hand-over: a few periods (one lost message is one
# late message), well before the gust set's divergence has tilted the vehicle.
PATIENCE = 0.1


class LateOdometry:
    """The fallback controller and when to hand over to it (the module's docstring)."""

    def __init__(
        self, fallback: NestedPDController, bound: float, patience: float = PATIENCE
    ) -> None:
        self.fallback = fallback
        self.bound = float(bound)
        self.patience = float(patience)
        self.engaged = False  # handed over
        self.lag: float | None = None  # s, the last message's
        self._previous: float | None = None  # the previous message's stamp
        self._late_since: float | None = None

    def due(self, now: float, stamp: float) -> bool:
        """Whether the loops are to be handed over at the message stamped ``stamp``
        received at ``now`` (sim s); True once."""
        previous, self._previous = self._previous, stamp
        if self.engaged:
            return False
        if previous is None or not 0.0 < stamp - previous <= MAX_GAP:
            self._late_since = None  # a first message, or after a gap: nothing to judge
            return False
        self.lag = (now - stamp) + (stamp - previous)
        if self.lag <= self.bound + STAMP_RESOLUTION:
            self._late_since = None
            return False
        if self._late_since is None:
            self._late_since = stamp
        if stamp - self._late_since < self.patience - STAMP_RESOLUTION:
            return False
        self.engaged = True
        return True

    def notice(self) -> str:
        """The warning line of the hand-over."""
        return (
            f'odometry {1000.0 * self.lag:.0f} ms late (its age plus the measurement period) '
            f"for {1000.0 * self.patience:.0f} ms, beyond the gust gains' "
            f'{1000.0 * self.bound:.0f} ms: flying on with the late-odometry gains'
        )
