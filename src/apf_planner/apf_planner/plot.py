"""A figure of a plan in the spirit of the paper's Fig. 3 (matplotlib, Agg; no ROS)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use('Agg')
import matplotlib.pyplot as plt
import numpy as np
from matplotlib import patheffects
from matplotlib.patches import Circle, Polygon

from apf_planner.field import PotentialField
from apf_planner.planner import PlanResult


def plot_plan(
    fld: PotentialField, results: list[PlanResult], out: str | Path, resolution: float = 0.05
) -> None:
    """Potential heat map, obstacles with their boundary points, walls, each path and its
    local-minimum events (predicted point, current position, neglected obstacles)."""
    scenario = fld.scenario
    lx, ly = (float(v) for v in scenario.field_size)
    xs = np.arange(resolution / 2, lx, resolution)
    ys = np.arange(resolution / 2, ly, resolution)
    gx, gy = np.meshgrid(xs, ys)
    grid = np.column_stack((gx.ravel(), gy.ravel()))
    u = fld.potential(grid).reshape(gx.shape)
    # The repulsion is unbounded near the points: clip so the attraction stays visible.
    u = np.minimum(u, np.percentile(u, 90))
    fig, ax = plt.subplots(figsize=(12, 6.2))
    mesh = ax.pcolormesh(gx, gy, u, shading='auto', cmap='viridis')
    fig.colorbar(mesh, ax=ax, label='potential U (clipped at its 90th percentile)')
    for obstacle in scenario.obstacles:
        if obstacle.is_circle:
            patch = Circle(obstacle.center, obstacle.radius, fc='0.35', ec='k')
        else:
            patch = Polygon(obstacle.vertices, closed=True, fc='0.35', ec='k')
        ax.add_patch(patch)
        c = obstacle.centroid()
        ax.text(
            c[0],
            c[1],
            f'{obstacle.name}\nRFC {obstacle.repulsive_gain:g}',
            ha='center',
            va='center',
            color='w',
            fontsize=8,
        )
    ax.plot(*fld.points.T, '.', color='orange', ms=3, label='equidistant points')
    ax.plot([0, lx, lx, 0, 0], [0, 0, ly, ly, 0], 'k-', lw=2)
    colors = {'plain': 'tab:red', 'verlet': 'w'}
    for r in results:
        label = f'{r.method}: {r.status}, {r.path_length_m:.2f} m'
        ax.plot(
            *r.waypoints.T,
            '-',
            color=colors.get(r.method, 'c'),
            lw=1.8,
            label=label,
            path_effects=[patheffects.Stroke(linewidth=3.2, foreground='k'), patheffects.Normal()],
        )
        if r.failure_point is not None and not r.reached:
            ax.plot(*r.failure_point, 'x', color=colors.get(r.method, 'c'), ms=12, mew=3)
        for k, e in enumerate(r.local_minima, 1):
            ax.plot(*e.predicted, 'o', mfc='none', mec='r', ms=10, mew=2)
            ax.plot(*e.position, 's', color='r', ms=4)
            ax.annotate(
                f'LM{k}: neglect {", ".join(e.neglected)}',
                e.predicted,
                xytext=(8, 8),
                textcoords='offset points',
                color='r',
                fontsize=8,
                bbox={'fc': 'w', 'alpha': 0.7, 'lw': 0},
            )
    ax.plot(*scenario.start, 'o', color='lime', ms=10, mec='k', label='start')
    ax.plot(*scenario.goal, '*', color='gold', ms=16, mec='k', label='goal')
    ax.set_xlim(-0.2, lx + 0.2)
    ax.set_ylim(-0.2, ly + 0.2)
    ax.set_aspect('equal')
    ax.set_xlabel('x (m)')
    ax.set_ylabel('y (m)')
    ax.set_title(f'{scenario.name}: APF path (red circles: predicted points of local minima)')
    ax.legend(loc='upper center', bbox_to_anchor=(0.5, -0.12), ncol=5, fontsize=8)
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    plt.close(fig)
