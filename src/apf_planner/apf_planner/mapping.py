"""A map built in flight: a log-odds occupancy grid over the field, updated from LiDAR scans
(:class:`apf_world.lidar.Scan`), given to the planner as the occupancy map its map path
already plans on (:class:`apf_world.occupancy.OccupancyMap`). No ROS.

The inverse sensor model: along each beam, the cells before the return are seen free
(``miss`` added to their log-odds), the cell of the return is seen occupied (``hit``
added); a beam with no return sees free up to ``range_max``, a dropped beam sees nothing.
Each cell is updated once a scan (a cell a return falls in is occupied, whatever other
beams crossed it), and its log-odds is clamped to [``clamp_low``, ``clamp_high``] so
that what moves away is seen free again after a few scans. The cells within the vehicle's
own radius are free: the vehicle is there. A return within a cell of the field's edge is
the wall, which the planner knows as the field's, and marks nothing. A cell reads
occupied from ``occupied_from``, free up to ``free_up_to``, unknown between (and before
any beam reached it); unknown cells are planned as free (optimistic) or as occupied, by
``unknown_is_free``, but for those within ``shadow`` of an occupied cell, planned
occupied: a surface seen from one side hides at least that much behind it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from apf_world.occupancy import FREE, OCCUPIED, UNKNOWN, OccupancyMap
from apf_world.sensing import DEFAULT_UNKNOWN

MAX_MAPPING_CELLS = 4_000_000  # the grid's budget (a 200 m square at 10 cm)


@dataclass(frozen=True)
class MappingSettings:
    """The grid's cell size (m) and the inverse sensor model's log-odds."""

    resolution: float = 0.1
    hit: float = 0.85  # log(0.7 / 0.3): a return, the cell occupied with p = 0.7
    miss: float = -0.4  # log(0.4 / 0.6): a beam through, free with p = 0.6
    clamp_low: float = -2.0
    clamp_high: float = 3.5
    occupied_from: float = 0.5  # log-odds from which a cell reads occupied
    free_up_to: float = -0.2  # log-odds up to which it reads free
    unknown_is_free: bool = DEFAULT_UNKNOWN == 'free'  # plan unknown cells as free
    # m: unknown cells this near an occupied one are planned occupied (what a surface
    # hides behind it: a wall seen from one side is at least this thick)
    shadow: float = 0.2


class LogOddsGrid:
    """The log-odds of the cells of ``bounds`` (x0, y0, x1, y1, the field), the grid's
    cells squares of ``settings.resolution`` from (x0, y0), row 0 at the bottom (as
    OccupancyGrid)."""

    def __init__(
        self,
        bounds: tuple[float, float, float, float],
        settings: MappingSettings | None = None,
        vehicle_radius: float = 0.0,
    ) -> None:
        self.settings = settings or MappingSettings()
        x0, y0, x1, y1 = (float(v) for v in bounds)
        r = self.settings.resolution
        width = max(1, math.ceil((x1 - x0) / r - 1e-9))
        height = max(1, math.ceil((y1 - y0) / r - 1e-9))
        if width * height > MAX_MAPPING_CELLS:
            raise ValueError(
                f'a map of {width} x {height} cells of {r:g} m: more than {MAX_MAPPING_CELLS}'
            )
        self.origin = (x0, y0)
        self.bounds = (x0, y0, x1, y1)
        self.log_odds = np.zeros((height, width))
        self.vehicle_radius = float(vehicle_radius)
        self.scans = 0
        self.version = 0  # counts the updates that changed what a cell reads

    @property
    def shape(self) -> tuple[int, int]:
        return self.log_odds.shape

    def _cells(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Flat cell indices of ``points`` (n, 2) inside the grid, and which were inside."""
        r = self.settings.resolution
        col = np.floor((points[:, 0] - self.origin[0]) / r).astype(np.int64)
        row = np.floor((points[:, 1] - self.origin[1]) / r).astype(np.int64)
        height, width = self.shape
        inside = (col >= 0) & (col < width) & (row >= 0) & (row < height)
        return row[inside] * width + col[inside], inside

    def update(self, scan: Any) -> None:
        """Add one scan (an :class:`apf_world.lidar.Scan`) by the inverse sensor model."""
        s = self.settings
        before = self.cells()
        ranges = np.asarray(scan.ranges, dtype=float)
        seen = ~np.isnan(ranges)
        hit = np.isfinite(ranges)
        reach = np.where(hit, ranges, scan.range_max)[seen]
        directions = scan.directions[seen]
        origin = np.asarray(scan.origin, dtype=float)
        # Free: samples every half cell from the sensor to half a cell short of the return.
        step = 0.5 * s.resolution
        count = int(np.ceil(reach.max(initial=0.0) / step)) + 1
        t = step * np.arange(count)
        free_t = t[None, :] < (reach - np.where(hit[seen], step, 0.0))[:, None]
        samples = origin + directions[:, None, :] * t[None, :, None]
        free, _ = self._cells(samples[free_t])
        ends = origin + directions[hit[seen]] * reach[hit[seen]][:, None]
        occupied, _ = self._cells(ends[~self._on_walls(ends)])
        free = np.setdiff1d(np.unique(free), occupied)
        flat = self.log_odds.reshape(-1)
        flat[free] += s.miss
        flat[np.unique(occupied)] += s.hit
        self._clear_vehicle(origin)
        np.clip(self.log_odds, s.clamp_low, s.clamp_high, out=self.log_odds)
        self.scans += 1
        if not np.array_equal(before, self.cells()):
            self.version += 1

    def _on_walls(self, points: np.ndarray) -> np.ndarray:
        """True for the returns within a cell of the field's edge: the walls, which the
        planner knows (they are the field), not cells of the map."""
        x0, y0, x1, y1 = self.bounds
        r = self.settings.resolution
        x, y = points[:, 0], points[:, 1]
        return (x < x0 + r) | (x > x1 - r) | (y < y0 + r) | (y > y1 - r)

    def _clear_vehicle(self, position: np.ndarray) -> None:
        """The cells within the vehicle's radius of ``position`` read free."""
        r, radius = self.settings.resolution, self.vehicle_radius
        n = math.ceil(radius / r) + 1
        offsets = np.arange(-n, n + 1) * r
        gx, gy = np.meshgrid(offsets, offsets)
        near = np.hypot(gx, gy) <= radius
        points = position + np.column_stack([gx[near], gy[near]])
        cells, _ = self._cells(points)
        flat = self.log_odds.reshape(-1)
        flat[cells] = np.minimum(flat[cells], self.settings.free_up_to - abs(self.settings.miss))

    def cells(self) -> np.ndarray:
        """The grid as OccupancyGrid values: 100 occupied, 0 free, -1 unknown."""
        s = self.settings
        out = np.full(self.shape, UNKNOWN, dtype=np.int8)
        out[self.log_odds >= s.occupied_from] = OCCUPIED
        out[self.log_odds <= s.free_up_to] = FREE
        return out

    def occupancy(self, unknown_is_free: bool | None = None, shadow: bool = True) -> OccupancyMap:
        """The built map as the planner plans on it: its unknown cells free or blocked by
        ``unknown_is_free`` (None: ``settings.unknown_is_free``; a grid with no cell free
        yet reads its unknown cells as free: an OccupancyMap has a free cell), those in a
        surface's ``shadow`` blocked (``shadow`` False: not)."""
        cells = self.cells()
        if unknown_is_free is None:
            unknown_is_free = self.settings.unknown_is_free
        steps = round(self.settings.shadow / self.settings.resolution) if shadow else 0
        if steps > 0 and (cells == OCCUPIED).any():
            from scipy import ndimage  # here: the planner without sensing never imports it

            near = ndimage.binary_dilation(cells == OCCUPIED, np.ones((3, 3), bool), steps)
            cells[near & (cells == UNKNOWN)] = OCCUPIED
        unknown_free = unknown_is_free or not (cells == FREE).any()
        return OccupancyMap(cells, self.settings.resolution, self.origin, unknown_free)


@dataclass(frozen=True)
class MapQuality:
    """The built map against the truth (:func:`truth_clearance`): ``coverage`` is the share
    of the cells wholly in free space (their centre farther than half a cell's diagonal
    from every solid) that the map reads free; ``false_occupied`` the share of the cells
    the map reads occupied that are wholly free; ``false_free`` the share of the cells it
    reads free whose centre is in a solid. A cell a surface crosses is right either way."""

    coverage: float
    false_occupied: float
    false_free: float

    @property
    def error(self) -> float:
        """The larger of the two kinds of error."""
        return max(self.false_occupied, self.false_free)


def truth_clearance(scenario: Any, grid: LogOddsGrid) -> np.ndarray:
    """The distance (m) from the centre of each grid cell to the nearest solid of
    ``scenario``'s world, 0 inside one: its static obstacles and the blocked cells of its
    map (moving obstacles are not in it)."""
    height, width = grid.shape
    r = grid.settings.resolution
    xs = grid.origin[0] + (np.arange(width) + 0.5) * r
    ys = grid.origin[1] + (np.arange(height) + 0.5) * r
    gx, gy = np.meshgrid(xs, ys)
    points = np.column_stack([gx.ravel(), gy.ravel()])
    d = np.full(len(points), np.inf)
    for obstacle in scenario.obstacles:
        if not obstacle.is_moving:
            d = np.minimum(d, np.maximum(obstacle.signed_distance(points), 0.0))
    if scenario.occupancy is not None:
        d = np.minimum(d, scenario.occupancy.clearance(points))
    return d.reshape(height, width)


def map_quality(grid: LogOddsGrid, truth: np.ndarray) -> MapQuality:
    """:class:`MapQuality` of ``grid`` against ``truth`` (:func:`truth_clearance`)."""
    cells = grid.cells()
    wholly_free = truth >= 0.5 * math.sqrt(2.0) * grid.settings.resolution
    occupied, free = cells == OCCUPIED, cells == FREE
    return MapQuality(
        coverage=float((free & wholly_free).sum() / max(1, wholly_free.sum())),
        false_occupied=float((occupied & wholly_free).sum() / max(1, occupied.sum())),
        false_free=float((free & (truth <= 0.0)).sum() / max(1, free.sum())),
    )
