"""PNG figures of a flight (``apf_analyze --plots DIR``), drawn with matplotlib's Agg."""

from __future__ import annotations

import io
from collections.abc import Collection
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use('Agg')  # files only, never a window

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.patches import Circle, Polygon, Rectangle

from apf_analysis.analyze import (
    FlightData,
    fleet_metrics,
    obstacle_tracks,
    signed,
    tracking_errors,
)
from apf_common.contracts import evasion, sim_status
from apf_world.map_image import free_extent, map_shades


def _save(fig, path: Path) -> Path:
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def draw_walls(ax, bounds: tuple[float, float, float, float]) -> None:
    """The field's walls, (xmin, ymin, xmax, ymax), as one black outline."""
    xmin, ymin, xmax, ymax = bounds
    ax.add_patch(
        Rectangle(
            (xmin, ymin),
            xmax - xmin,
            ymax - ymin,
            fill=False,
            edgecolor='black',
            linewidth=2.0,
            label='walls',
        )
    )


def draw_map(ax, occupancy) -> None:
    """An occupancy map under everything: blocked cells dark, unknown ones grey."""
    shades, extent = map_shades(occupancy)
    ax.imshow(
        shades, extent=extent, origin='lower', cmap='Greys', vmin=0.0, vmax=1.0,
        interpolation='nearest', zorder=0,
    )  # fmt: skip
    ax.add_patch(Rectangle((0, 0), 0, 0, color=plt.get_cmap('Greys')(0.85), label='map'))


def view_on_map(ax, occupancy, points: list[np.ndarray]) -> None:
    """Limits on the map's free part and on ``points`` ((N, 2) each), equal scale."""
    xmin, ymin, xmax, ymax = free_extent(occupancy)
    for p in points:
        finite = p[np.isfinite(p).all(axis=1)] if len(p) else p
        if len(finite):
            xmin, ymin = min(xmin, finite[:, 0].min()), min(ymin, finite[:, 1].min())
            xmax, ymax = max(xmax, finite[:, 0].max()), max(ymax, finite[:, 1].max())
    ax.set_xlim(xmin, xmax)
    ax.set_ylim(ymin, ymax)


def plot_field(flight: FlightData, path: Path) -> Path:
    """The field from above: walls (or the map), obstacles, planned path, flown track,
    local minima."""
    built = flight.built_map
    if built is None:
        fig, ax = plt.subplots(figsize=(10, 5))
    else:  # flown on its scans: the world beside the map as the vehicle built it
        fig, (ax, ax_built) = plt.subplots(1, 2, figsize=(16, 5))
        _draw_built_map(ax_built, flight)
    if flight.occupancy is not None:
        draw_map(ax, flight.occupancy)
    if flight.field_bounds is not None:
        draw_walls(ax, flight.field_bounds)
    _draw_world_obstacles(ax, flight)
    _draw_obstacle_tracks(ax, flight)
    _draw_evasions(ax, flight)
    _draw_plans(ax, flight)
    _draw_flown_track(ax, flight)
    _draw_local_minima(ax, flight)
    ax.set_aspect('equal')
    ax.autoscale_view()
    if flight.occupancy is not None:
        shown = [flight.odom_p[:, :2]] + ([flight.plan[:, :2]] if flight.plan is not None else [])
        view_on_map(ax, flight.occupancy, shown)
    ax.set_xlabel('x [m]')
    ax.set_ylabel('y [m]')
    ax.set_title('Field from above: planned path and flown track')
    ax.grid(True, alpha=0.3)
    ax.legend(loc='upper left', bbox_to_anchor=(1.01, 1.0), fontsize=8)
    return _save(fig, path)


def _draw_built_map(ax, flight: FlightData) -> None:
    """The map built in flight (planner/map's last): occupied dark, unknown grey, with the
    walls and the flown track, on the same scale."""
    draw_map(ax, flight.built_map)
    if flight.field_bounds is not None:
        draw_walls(ax, flight.field_bounds)
    _draw_flown_track(ax, flight)
    ax.set_aspect('equal')
    ax.autoscale_view()
    view_on_map(ax, flight.occupancy or flight.built_map, [flight.odom_p[:, :2]])
    ax.set_xlabel('x [m]')
    ax.set_ylabel('y [m]')
    ax.set_title('The map built in flight from the scans (grey: unknown)')
    ax.grid(True, alpha=0.3)


def _draw_world_obstacles(ax, flight: FlightData) -> None:
    """The obstacles where they were last seen, and the moving ones where they started
    (dashed outlines)."""
    if not flight.obstacles:
        return
    labelled = False
    first, last = flight.obstacles[0][1], flight.obstacles[-1][1]
    for obstacle in last:
        _draw_obstacle(ax, obstacle, None if labelled else 'obstacles')
        labelled = True
    moved = [
        o for o, n in zip(first, last, strict=False) if not np.allclose(o.centroid(), n.centroid())
    ]
    for i, obstacle in enumerate(moved):
        label = 'obstacles at start (moving)' if i == 0 else None
        outline = {'fill': False, 'linestyle': '--', 'edgecolor': 'tab:gray', 'label': label}
        if obstacle.is_circle:
            ax.add_patch(Circle(obstacle.center, obstacle.radius, **outline))
        else:
            ax.add_patch(Polygon(obstacle.vertices, closed=True, **outline))


def _draw_obstacle_tracks(ax, flight: FlightData) -> None:
    """The moving obstacles' tracks (their centres, from world/obstacles), an arrow at the
    end showing where each went."""
    for i, (_name, (_, xy)) in enumerate(sorted(obstacle_tracks(flight).items())):
        ax.plot(
            xy[:, 0],
            xy[:, 1],
            ':',
            color='tab:purple',
            linewidth=1.8,
            zorder=3,
            label='moving obstacle tracks' if i == 0 else None,
        )
        if len(xy) > 1 and np.linalg.norm(xy[-1] - xy[-2]) > 0.0:
            ax.annotate(
                '',
                xy=xy[-1],
                xytext=xy[-2],
                arrowprops={'arrowstyle': '->', 'color': 'tab:purple'},
                zorder=3,
            )


def _draw_evasions(ax, flight: FlightData) -> None:
    """Where the vehicle was when each evasive action started."""
    starts = evasion.start_stamps(flight.evasions)
    if starts and len(flight.odom_t):
        x = np.interp(starts, flight.odom_t, flight.odom_p[:, 0])
        y = np.interp(starts, flight.odom_t, flight.odom_p[:, 1])
        ax.plot(x, y, 'D', color='tab:purple', markersize=6, zorder=6, label='evasive actions')


def _draw_plans(ax, flight: FlightData) -> None:
    """The earlier plans faint, the last one dashed."""
    for i, (_, plan) in enumerate(flight.plans[:-1]):
        ax.plot(
            plan[:, 0],
            plan[:, 1],
            color='tab:blue',
            alpha=0.3,
            linewidth=1,
            label='earlier plans' if i == 0 else None,
        )
    if flight.plan is not None:
        # Waypoint dots only when few: the planner's dense paths would hide the track.
        style = '.--' if len(flight.plan) <= 40 else '--'
        ax.plot(
            flight.plan[:, 0],
            flight.plan[:, 1],
            style,
            color='tab:blue',
            markersize=4,
            linewidth=1.2,
            zorder=4,
            label='planned path (last plan)',
        )


def _draw_flown_track(ax, flight: FlightData) -> None:
    """The flown track with its start, the first collision and the goal."""
    if len(flight.odom_p):
        ax.plot(
            flight.odom_p[:, 0],
            flight.odom_p[:, 1],
            color='tab:orange',
            linewidth=2.5,
            alpha=0.85,
            zorder=3,
            label='flown track',
        )
        ax.plot(*flight.odom_p[0, :2], 'o', color='tab:green', zorder=5, label='start')
    hits = [s for s in flight.statuses if sim_status.collided(s) and _is_xy(s.get('position'))]
    if hits:
        x, y = hits[0]['position'][:2]
        label = f'collision ({hits[0].get("object")})'
        ax.plot(x, y, 'X', color='black', markersize=12, zorder=6, label=label)
    goal = flight.goal
    if goal is not None:
        ax.plot(*goal, '*', color='tab:red', markersize=14, label='goal')


def _draw_local_minima(ax, flight: FlightData) -> None:
    """The planner's local-minimum events: the predicted points and the waypoints."""
    predicted = [e['predicted'] for e in flight.events if _is_xy(e.get('predicted'))]
    positions = [e['position'] for e in flight.events if _is_xy(e.get('position'))]
    if predicted:
        p = np.array(predicted, dtype=float)
        ax.plot(
            p[:, 0],
            p[:, 1],
            'x',
            color='tab:purple',
            markersize=9,
            mew=2,
            label='local minimum (predicted)',
        )
    if positions:
        p = np.array(positions, dtype=float)
        ax.plot(
            p[:, 0],
            p[:, 1],
            's',
            color='tab:purple',
            fillstyle='none',
            markersize=8,
            label='local minimum (waypoint)',
        )


def _is_xy(value) -> bool:
    return isinstance(value, list | tuple) and len(value) >= 2


def plot_position_error(flight: FlightData, path: Path) -> Path:
    t, errors = tracking_errors(flight)
    fig, ax = plt.subplots(figsize=(9, 4))
    ax.plot(t - flight.t0, errors, color='tab:red', label='|reference - position|')
    if len(errors):
        rmse = float(np.sqrt(np.mean(errors**2)))
        ax.axhline(rmse, color='gray', linestyle='--', label=f'RMSE {rmse:.3f} m')
    ax.set_xlabel('time since the first odometry [s]')
    ax.set_ylabel('position error [m]')
    ax.set_title('Tracking error: reference vs. odometry')
    ax.grid(True, alpha=0.3)
    ax.legend()
    return _save(fig, path)


def plot_altitude(flight: FlightData, path: Path) -> Path:
    fig, ax = plt.subplots(figsize=(9, 4))
    ax.plot(flight.odom_t - flight.t0, flight.odom_p[:, 2], label='altitude (odometry)')
    if len(flight.reference_t):
        ax.plot(
            flight.reference_t - flight.t0,
            flight.reference_p[:, 2],
            '--',
            label='reference altitude',
        )
    ax.set_xlabel('time since the first odometry [s]')
    ax.set_ylabel('z [m]')
    ax.set_title('Altitude over time')
    ax.grid(True, alpha=0.3)
    ax.legend()
    return _save(fig, path)


def plot_rotor_speeds(flight: FlightData, path: Path) -> Path:
    fig, ax = plt.subplots(figsize=(9, 4))
    for k in range(flight.rotor_w.shape[1]):
        ax.plot(
            flight.rotor_t - flight.t0, flight.rotor_w[:, k], linewidth=1, label=f'rotor {k + 1}'
        )
    ax.set_xlabel('time since the first odometry [s]')
    ax.set_ylabel('rotor speed [rad/s]')
    ax.set_title('Actual rotor speeds')
    ax.grid(True, alpha=0.3)
    ax.legend()
    return _save(fig, path)


FIGURES = ('field.png', 'position_error.png', 'altitude.png', 'rotor_speeds.png')
FLEET_FIGURE = 'fleet.png'  # beside the vehicles' folders of figures


def warm_up() -> None:
    """Draw and encode one small figure with text, off screen: matplotlib's first figure
    loads the fonts and the renderer, so a process that will draw later does it ahead."""
    fig, ax = plt.subplots(figsize=(2, 1))
    ax.plot([0, 1], [0, 1], label='warm-up')
    ax.set_title('warm-up')
    ax.legend()
    fig.tight_layout()
    fig.savefig(io.BytesIO(), format='png', dpi=30)
    plt.close(fig)


def write_plots(
    flight: FlightData, directory: str | Path, only: Collection[str] | None = None
) -> tuple[list[Path], list[str]]:
    """Write every figure the data allows; returns (written files, skipped with reason).

    ``only``: the names (of :data:`FIGURES`) to draw, None for all. A figure that cannot
    be drawn from what the bag holds (values a damaged or foreign bag makes unplottable)
    is skipped with the reason, never raised; an OSError (the folder cannot be written)
    is raised.
    """
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    written: list[Path] = []
    skipped: list[str] = []
    have_odom = len(flight.odom_t) > 0
    figures = (
        (
            'field.png',
            plot_field,
            have_odom or bool(flight.plans) or bool(flight.obstacles),
            'no odometry, plan or obstacles',
        ),
        (
            'position_error.png',
            plot_position_error,
            len(tracking_errors(flight)[1]) > 0,
            'no reference within the odometry',
        ),
        ('altitude.png', plot_altitude, have_odom, 'no odometry'),
        ('rotor_speeds.png', plot_rotor_speeds, len(flight.rotor_t) > 0, 'no rotor speeds'),
    )
    for name, draw, possible, missing in figures:
        if only is not None and name not in only:
            continue
        if not possible:
            skipped.append(f'{name}: {missing}')
            continue
        try:
            written.append(draw(flight, directory / name))
        except OSError:
            plt.close('all')
            raise
        except Exception as err:  # matplotlib's errors on unplottable data have no common base
            plt.close('all')
            skipped.append(f'{name}: cannot be drawn from this data ({type(err).__name__}: {err})')
    return written, skipped


def _draw_obstacle(ax, obstacle, label: str | None) -> None:
    if obstacle.is_circle:
        patch = Circle(obstacle.center, obstacle.radius, color='tab:gray', alpha=0.6, label=label)
    else:
        patch = Polygon(obstacle.vertices, closed=True, color='tab:gray', alpha=0.6, label=label)
    ax.add_patch(patch)
    ax.annotate(obstacle.name, obstacle.centroid(), ha='center', va='center', fontsize=8)


def plot_fleet(
    flights: dict[str, FlightData], path: Path, fleet: dict[str, Any] | None = None
) -> Path:
    """The fleet from above: the field, the world's obstacles, every vehicle's track in a
    colour of its own with its start and goal, and the fleet's closest approach (the two
    vehicles where they were then, joined): ``fleet``'s (the analysis's
    :func:`apf_analysis.analyze.fleet_metrics`), else over the whole recording."""
    fig, ax = plt.subplots(figsize=(10, 5))
    names = sorted(flights)
    bounds = next((f.field_bounds for f in flights.values() if f.field_bounds), None)
    occupancy = next((f.occupancy for f in flights.values() if f.occupancy is not None), None)
    if occupancy is not None:
        draw_map(ax, occupancy)
    if bounds is not None:
        draw_walls(ax, bounds)
    _draw_fleet_obstacles(ax, flights)
    collided = _draw_vehicles(ax, flights)
    ax.plot([], [], 'o', color='gray', markerfacecolor='none', markeredgewidth=2.0, label='start')
    ax.plot([], [], '*', color='gray', markeredgecolor='black', markersize=12, label='goal')
    if collided:
        ax.plot(
            [], [], 'X', color='black', markersize=10, label='collision: ' + ', '.join(collided)
        )
    _draw_closest_approach(ax, (fleet or fleet_metrics(flights))['closest_approach'])
    ax.set_aspect('equal')
    ax.autoscale_view()
    if occupancy is not None:
        view_on_map(ax, occupancy, [f.odom_p[:, :2] for f in flights.values()])
    ax.set_xlabel('x [m]')
    ax.set_ylabel('y [m]')
    ax.set_title(f'Fleet from above: {len(names)} vehicles')
    ax.grid(True, alpha=0.3)
    ax.legend(loc='upper left', bbox_to_anchor=(1.01, 1.0), fontsize=8)
    return _save(fig, path)


def _draw_fleet_obstacles(ax, flights: dict[str, FlightData]) -> None:
    """The world's obstacles as the first vehicle last saw them, less the other vehicles
    (drawn as their tracks instead)."""
    world = next((f.obstacles[-1][1] for f in flights.values() if f.obstacles), ())
    labelled = False
    for obstacle in world:
        if obstacle.name in flights:
            continue
        _draw_obstacle(ax, obstacle, None if labelled else 'obstacles')
        labelled = True


def _draw_vehicles(ax, flights: dict[str, FlightData]) -> list[str]:
    """Each vehicle's track, start, goal and first collision in a colour of its own;
    returns the collisions, ``name (object)``."""
    colours = plt.rcParams['axes.prop_cycle'].by_key()['color']
    collided: list[str] = []
    for i, name in enumerate(sorted(flights)):
        flight, colour = flights[name], colours[i % len(colours)]
        if len(flight.odom_p):
            ax.plot(
                flight.odom_p[:, 0],
                flight.odom_p[:, 1],
                color=colour,
                linewidth=2.2,
                alpha=0.85,
                zorder=3,
                label=f'{name} track',
            )
            # Hollow and above the goals: in a swap one vehicle starts on another's goal.
            ax.plot(
                *flight.odom_p[0, :2],
                'o',
                color=colour,
                markerfacecolor='none',
                markeredgewidth=2.0,
                markersize=15,
                zorder=6,
            )
        goal = flight.goal
        if goal is not None:
            ax.plot(*goal, '*', color=colour, markeredgecolor='black', markersize=14, zorder=5)
        hits = [s for s in flight.statuses if sim_status.collided(s) and _is_xy(s.get('position'))]
        if hits:
            ax.plot(*hits[0]['position'][:2], 'X', color='black', markersize=12, zorder=7)
            collided.append(f'{name} ({hits[0].get("object")})')
    return collided


def _draw_closest_approach(ax, closest: dict[str, Any] | None) -> None:
    """The two vehicles of the fleet's closest approach where they were then, joined."""
    if closest is None:
        return
    first, second = closest['vehicles']
    xy = np.array([closest['positions'][first], closest['positions'][second]])
    ax.plot(
        xy[:, 0],
        xy[:, 1],
        'k--',
        marker='o',
        markerfacecolor='none',
        markersize=10,
        zorder=7,
        label=(
            f'closest approach {signed(closest["clearance_m"], 2)} m '
            f'({first}-{second}, t = {closest["time_s"]:.1f} s)'
        ),
    )


def write_fleet_plots(
    flights: dict[str, FlightData],
    directory: str | Path,
    only: Collection[str] | None = None,
    fleet: dict[str, Any] | None = None,
) -> tuple[list[Path], list[str]]:
    """Each vehicle's figures (:func:`write_plots`) in ``directory/<name>/``, and the fleet's
    (:data:`FLEET_FIGURE`) in ``directory``, drawn with the share that holds the field
    (``only``: a share of :data:`FIGURES`, None for all; ``fleet``: the analysis's fleet
    metrics, whose closest approach is marked). Returns (written, skipped)."""
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    written: list[Path] = []
    skipped: list[str] = []
    if only is None or 'field.png' in only:
        if any(len(f.odom_t) for f in flights.values()):
            try:
                written.append(plot_fleet(flights, directory / FLEET_FIGURE, fleet))
            except OSError:
                plt.close('all')
                raise
            except Exception as err:  # as write_plots: skipped with the reason
                plt.close('all')
                skipped.append(f'{FLEET_FIGURE}: cannot be drawn ({type(err).__name__}: {err})')
        else:
            skipped.append(f'{FLEET_FIGURE}: no odometry')
    for name in sorted(flights):
        more, missed = write_plots(flights[name], directory / name, only)
        written += more
        skipped += [f'{name}/{reason}' for reason in missed]
    return written, skipped
