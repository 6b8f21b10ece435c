"""What a vehicle knows of the world, beyond the paper: ``sensing: {mode: known}`` (the
default: the scenario's obstacles and map are known up front) or ``mode: lidar`` (the
vehicle is told nothing of them and flies on its LiDAR's scans: docs/scenarios.md,
'Sensing'). The other keys set the LiDAR (:class:`apf_world.lidar.LidarSettings`) and how
the map built in flight plans its unknown cells.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any

from apf_common.limits import (
    MAX_LIDAR_BEAMS,
    MAX_LIDAR_DROPOUT,
    MAX_LIDAR_NOISE,
    MAX_LIDAR_RANGE,
    MAX_LIDAR_RATE,
    MIN_LIDAR_RATE,
)
from apf_common.safe_yaml import excerpt
from apf_world.air import check_seed
from apf_world.lidar import LidarSettings
from apf_world.scenario_values import ScenarioError, _mapping, _number

KNOWN, LIDAR = 'known', 'lidar'
SENSING_MODES = (KNOWN, LIDAR)
UNKNOWN_PLANNED = ('free', 'occupied')  # how the built map's unknown cells are planned
DEFAULT_UNKNOWN = 'free'  # optimistic: a plan may cross what no beam has reached yet
SENSING_KEYS = {'mode', 'beams', 'range', 'rate', 'noise', 'dropout', 'seed', 'unknown'}
_DEFAULT = LidarSettings()


@dataclass(frozen=True)
class Sensing:
    """The scenario's ``sensing:``: the ``mode``, the LiDAR's ``beams``, ``range`` (m),
    ``rate`` (Hz), ``noise`` (m), ``dropout`` and ``seed``, and whether the built map's
    ``unknown`` cells are planned free or occupied."""

    mode: str = KNOWN
    beams: int = _DEFAULT.beams
    range: float = _DEFAULT.range_max
    rate: float = _DEFAULT.rate
    noise: float = _DEFAULT.noise
    dropout: float = _DEFAULT.dropout
    seed: int = _DEFAULT.seed
    unknown: str = DEFAULT_UNKNOWN

    @property
    def lidar(self) -> bool:
        """Whether the vehicle flies on its scans."""
        return self.mode == LIDAR

    def lidar_settings(self) -> LidarSettings:
        """The scanner these keys describe (a full turn of beams)."""
        return replace(
            _DEFAULT,
            beams=self.beams,
            range_max=self.range,
            rate=self.rate,
            noise=self.noise,
            dropout=self.dropout,
            seed=self.seed,
        )


def parse_sensing(raw: dict) -> Sensing:
    """The ``sensing`` key of a scenario mapping (absent: ``mode: known``)."""
    if 'sensing' not in raw:
        return Sensing()
    value = _mapping(raw['sensing'], 'sensing', SENSING_KEYS)
    mode = value.get('mode', KNOWN)
    if mode not in SENSING_MODES:
        raise ScenarioError(f'sensing.mode: expected known or lidar, got {excerpt(mode)}')
    if mode == KNOWN and set(value) - {'mode'}:
        extra = sorted(set(value) - {'mode'})[0]
        raise ScenarioError(f'sensing.{extra}: only with sensing.mode: lidar (the mode is known)')
    beams = value.get('beams', _DEFAULT.beams)
    if isinstance(beams, bool) or not isinstance(beams, int) or not 1 <= beams <= MAX_LIDAR_BEAMS:
        raise ScenarioError(
            f'sensing.beams: expected an integer in [1, {MAX_LIDAR_BEAMS}], got {excerpt(beams)}'
        )
    unknown = value.get('unknown', DEFAULT_UNKNOWN)
    if unknown not in UNKNOWN_PLANNED:
        raise ScenarioError(f'sensing.unknown: expected free or occupied, got {excerpt(unknown)}')
    return Sensing(
        mode=mode,
        beams=beams,
        range=_number(
            value.get('range', _DEFAULT.range_max), 'sensing.range', positive=True,
            low=_DEFAULT.range_min, high=MAX_LIDAR_RANGE, unit='m',
        ),
        rate=_number(
            value.get('rate', _DEFAULT.rate), 'sensing.rate', positive=True,
            low=MIN_LIDAR_RATE, high=MAX_LIDAR_RATE, unit='Hz',
        ),
        noise=_number(
            value.get('noise', _DEFAULT.noise), 'sensing.noise', non_negative=True,
            high=MAX_LIDAR_NOISE, unit='m',
        ),
        dropout=_number(
            value.get('dropout', _DEFAULT.dropout), 'sensing.dropout', non_negative=True,
            high=MAX_LIDAR_DROPOUT,
        ),
        seed=check_seed(value.get('seed', _DEFAULT.seed), 'sensing.seed'),
        unknown=unknown,
    )  # fmt: skip


def told_world(scenario: Any) -> Any:
    """The world a vehicle flying on its scans is told: the field (its walls), its start
    and goal, the planner's settings and the fleet's other vehicles (they say where they
    are); none of the scenario's obstacles, no map."""
    vehicles = tuple(o for o in scenario.obstacles if o.vehicle)
    return replace(scenario, obstacles=vehicles, occupancy=None)
