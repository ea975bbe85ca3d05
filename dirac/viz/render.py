"""``dirac render``: a recorded run (an LCM log) as a picture or an animation,
from the same fleet model as the browser view. PNG: the final frame with
every robot's path, the zones, their leaders, the super-leader, the jobs and
the migration mandates; GIF (pillow) or MP4 (ffmpeg): the run frame by frame."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np

from .model import DONE, OPEN, STATUS
from .paths import draw_paths, map_axes, save
from .scene import Scene

STATE_COLOURS = ("#2e7d32", "#1565c0", "#ef6c00", "#757575", "#c62828", "#111111")
JOB_COLOURS = ("#d81b60", "#fb8c00", "#555555")
MAX_FRAMES = 150  # an animation shows at most this many frames (evenly chosen)


class RenderError(ValueError):
    """The output cannot be written as asked (format, missing ffmpeg, nothing to draw)."""


def trajectories(frames: list[dict]) -> tuple[list[int], np.ndarray]:
    """Robot ids and a frames x robots array of cells: a robot not yet seen
    stands where it is first seen (robots never placed are left out)."""
    first: dict[int, int] = {}
    for f in frames:
        for r in f["robots"]:
            if r[1] >= 0 and r[0] not in first:
                first[r[0]] = r[1]
    ids = sorted(first)
    col = {r: k for k, r in enumerate(ids)}
    traj = np.empty((len(frames), len(ids)), dtype=np.int64)
    cur = np.array([first[r] for r in ids], dtype=np.int64)
    for i, f in enumerate(frames):
        for r in f["robots"]:
            if r[1] >= 0 and r[0] in col:
                cur[col[r[0]]] = r[1]
        traj[i] = cur
    return ids, traj


def render(frames: list[dict], scene: Scene, out: str | Path, title: str = "", fps: int = 10) -> tuple[Path, int]:
    """Write ``out`` (.png, .gif or .mp4); returns (path, frames written)."""
    if not frames:
        raise RenderError("the log has no DiRAC events to draw")
    out = Path(out)
    kind = out.suffix.lower()
    if kind == ".png":
        return render_png(frames, scene, out, title), 1
    if kind in (".gif", ".mp4"):
        return render_animation(frames, scene, out, title, fps)
    raise RenderError(f"{out}: write .png, .gif or .mp4")


def render_png(frames: list[dict], scene: Scene, out: Path, title: str = "") -> Path:
    grid, w = scene.grid, scene.grid.width
    ids, traj = trajectories(frames)
    fig, ax = map_axes(grid, scene.layout)
    _bands(ax, scene)
    for k, colour in enumerate(draw_paths(ax, traj, w, lw=1.1, alpha=0.75)):
        r, c = divmod(int(traj[-1, k]), w)
        ax.plot(c, r, "s", color=colour, ms=4, mfc="none")
    last = frames[-1]
    _jobs(ax, last["jobs"], w, ms=5)
    _leaders(ax, last, w, labels=True)
    seen = {}
    for f in frames:
        for md in f["mandates"]:
            seen[tuple(md)] = md
    for md in seen.values():
        _mandate(ax, scene, md)
    jobs = last["jobs"]
    done = sum(1 for j in jobs if j[2] == DONE)
    head = title or "DiRAC run"
    sub = (f"{len(ids)} robots, tick {last['tick']}, {last['t'] / 1000:.1f} s, {done}/{len(jobs)} jobs done, "
           f"{len(seen)} mandates\n(o start, square end, x job: black done / red open, star leader, "
           "red star super-leader, arrow mandate)")
    return save(fig, ax, grid, f"{head}: {sub}", out, dpi=110, fontsize=8)


def render_animation(frames: list[dict], scene: Scene, out: Path, title: str, fps: int) -> tuple[Path, int]:
    import matplotlib.animation as animation

    if out.suffix.lower() == ".mp4":
        if shutil.which("ffmpeg") is None:
            raise RenderError("an .mp4 needs ffmpeg, which is not installed (apt-get install ffmpeg); "
                              "write a .gif (pillow) instead")
        writer = animation.FFMpegWriter(fps=fps)
    else:
        writer = animation.PillowWriter(fps=fps)
    picks = np.unique(np.linspace(0, len(frames) - 1, min(MAX_FRAMES, len(frames))).round().astype(int)).tolist()
    grid = scene.grid
    fig, ax = map_axes(grid, scene.layout)
    _bands(ax, scene)
    ax.set_xlim(-0.5, grid.width - 0.5)
    ax.set_ylim(grid.height - 0.5, -0.5)
    ax.set_xticks([])
    ax.set_yticks([])
    dynamic: list = []
    out.parent.mkdir(parents=True, exist_ok=True)
    with writer.saving(fig, str(out), dpi=80):
        for i in picks:
            for a in dynamic:
                a.remove()
            dynamic = _frame_artists(ax, scene, frames[i])
            ax.set_title(f"{title or 'DiRAC run'}: tick {frames[i]['tick']}, t {frames[i]['t'] / 1000:.1f} s",
                         fontsize=9)
            writer.grab_frame()
    import matplotlib.pyplot as plt

    plt.close(fig)
    return out, len(picks)


def _frame_artists(ax, scene: Scene, f: dict) -> list:
    w = scene.grid.width
    arts = _jobs(ax, f["jobs"], w, ms=4)
    robots = [r for r in f["robots"] if r[1] >= 0]
    if robots:
        cells = np.array([r[1] for r in robots])
        rows, cols = np.divmod(cells, w)
        colours = [STATE_COLOURS[r[3]] for r in robots]
        arts.append(ax.scatter(cols, rows, c=colours, s=18, marker="s", zorder=3))
    arts += _leaders(ax, f, w, labels=False)
    for md in f["mandates"]:
        arts += _mandate(ax, scene, md)
    return arts


def _bands(ax, scene: Scene) -> None:
    from matplotlib.patches import Rectangle

    for z in scene.layout.zones:
        r0, r1, c0, c1 = scene.layout.band(z.id)
        ax.add_patch(Rectangle((c0 - 0.5, r0 - 0.5), c1 - c0 + 1, r1 - r0 + 1, fill=True, fc=(0.1, 0.4, 0.9, 0.05),
                               ec="none"))


def _jobs(ax, jobs: list, w: int, ms: float) -> list:
    arts = []
    for state in (DONE, 1, OPEN):
        cells = [j[1] for j in jobs if j[2] == state and j[1] >= 0]
        if cells:
            rows, cols = np.divmod(np.array(cells), w)
            arts += ax.plot(cols, rows, "x", color=JOB_COLOURS[state], ms=ms, mew=1.2, zorder=2)
    return arts


def _leaders(ax, f: dict, w: int, labels: bool) -> list:
    at = {r[0]: r[1] for r in f["robots"] if r[1] >= 0}
    arts = []
    for z in f["zones"]:
        if z[1] in at:
            r, c = divmod(at[z[1]], w)
            if labels:  # the final picture: a star and its name
                arts += ax.plot(c, r, "*", color="gold", ms=13, mec="k", mew=0.8, zorder=4)
                arts.append(ax.text(c + 0.6, r, f"L{z[0]}:r{z[1]}", fontsize=7, zorder=5))
            else:  # an animation frame: a ring around the robot, which stays visible
                arts += ax.plot(c, r, "o", mfc="none", mec="#f9a825", ms=11, mew=2, zorder=4)
    sup = f["super"][0]
    if sup in at:
        r, c = divmod(at[sup], w)
        if labels:
            arts += ax.plot(c, r, "*", color="red", ms=8, mec="k", mew=0.5, zorder=5)
        else:
            arts += ax.plot(c, r, "o", mfc="none", mec="#d50000", ms=15, mew=2, zorder=4)
    return arts


def _mandate(ax, scene: Scene, md: list) -> list:
    zs = scene.layout.zones
    if not (0 <= md[0] < len(zs) and 0 <= md[1] < len(zs)):
        return []
    (x0, y0), (x1, y1) = zs[md[0]].centroid, zs[md[1]].centroid
    a = ax.annotate("", xy=(x0 + 0.7 * (x1 - x0), y0 + 0.7 * (y1 - y0)),
                    xytext=(x0 + 0.3 * (x1 - x0), y0 + 0.3 * (y1 - y0)),
                    arrowprops=dict(arrowstyle="-|>", color="#8e24aa", lw=2.5), zorder=6)
    t = ax.text((x0 + x1) / 2, (y0 + y1) / 2 - 0.6, f"{md[2]}", color="#8e24aa", fontsize=8, zorder=6)
    return [a, t]


__all__ = ["render", "RenderError", "trajectories", "STATUS"]
