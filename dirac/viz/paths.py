"""A picture of a planned run: map, zones, every robot's path, starts and goals."""

from __future__ import annotations

from pathlib import Path
from typing import Sequence

import numpy as np

from ..world.grid import Cell, Grid
from ..world.zones import ZoneLayout


def render_paths(
    grid: Grid,
    zones: ZoneLayout,
    configs: Sequence[Sequence[Cell]],
    goals: Sequence[Cell],
    out: str | Path,
    title: str = "",
) -> Path:
    """Write a PNG of the run and return its path."""
    traj = np.asarray(configs)
    fig, ax = map_axes(grid, zones)
    w = grid.width
    for i, color in enumerate(draw_paths(ax, traj, w, lw=1.2, alpha=0.8)):
        gr, gc = divmod(goals[i], w)
        ax.plot(gc, gr, "x", color=color, ms=5, mew=1.5)
    title = title or f"{traj.shape[1]} robots, {len(configs) - 1} steps (o start, x goal)"
    return save(fig, ax, grid, title, out, dpi=120)


def map_axes(grid: Grid, zones: ZoneLayout):
    """A figure of the map (obstacles grey) with the zone cores drawn: (fig, ax)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    h, w = grid.height, grid.width
    fig, ax = plt.subplots(figsize=(min(12, 2 + w / 4), min(12, 2 + h / 4)))
    ax.imshow(~grid.free, cmap="Greys", vmin=0, vmax=1.6, origin="upper")
    _zones(ax, zones)
    return fig, ax


def draw_paths(ax, traj: np.ndarray, width: int, lw: float, alpha: float) -> list:
    """Each robot's path (a column of ``traj``, cells per step), its start
    as a dot; returns each robot's colour for the caller's own markers."""
    import matplotlib.pyplot as plt

    cmap = plt.get_cmap("tab20")
    colors = []
    for i in range(traj.shape[1]):
        rows, cols = np.divmod(traj[:, i], width)
        color = cmap(i % 20)
        ax.plot(cols, rows, "-", color=color, lw=lw, alpha=alpha)
        ax.plot(cols[0], rows[0], "o", color=color, ms=4)
        colors.append(color)
    return colors


def save(fig, ax, grid: Grid, title: str, out: str | Path, dpi: int, fontsize: float | None = None) -> Path:
    """Frame the map, title it, write the PNG (its folder made) and close the figure."""
    import matplotlib.pyplot as plt

    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    ax.set_xlim(-0.5, grid.width - 0.5)
    ax.set_ylim(grid.height - 0.5, -0.5)
    ax.set_xticks([])
    ax.set_yticks([])
    ax.set_title(title, **({} if fontsize is None else {"fontsize": fontsize}))
    fig.tight_layout()
    fig.savefig(out, dpi=dpi)
    plt.close(fig)
    return out


def _zones(ax, zones: ZoneLayout) -> None:
    """Zone cores as dashed rectangles with their ids."""
    from matplotlib.patches import Rectangle

    for z in zones.zones:
        ax.add_patch(
            Rectangle(
                (z.col0 - 0.5, z.row0 - 0.5),
                z.col1 - z.col0 + 1,
                z.row1 - z.row0 + 1,
                fill=False,
                ls="--",
                lw=1,
                ec="tab:blue",
            )
        )
        if len(zones) > 1:
            ax.text(z.col0, z.row0, f"z{z.id}", color="tab:blue", fontsize=7, va="top")
