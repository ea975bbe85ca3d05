"""``dirac render`` of a recorded simulated run: a PNG, a GIF with the frames
asked for, MP4 only with ffmpeg, and clear errors on bad input."""

from __future__ import annotations

import shutil
import subprocess

import numpy as np
import pytest
from PIL import Image

from dirac.cli import main as dirac_main
from dirac.viz.log import read_log
from dirac.viz.model import frames
from dirac.viz.render import MAX_FRAMES, RenderError, render, trajectories
from dirac.viz.scene import scene_of

from viz_runs import recorded


@pytest.fixture(scope="module")
def run():
    path, fleet, _ = recorded()
    log = read_log(path)
    scene = scene_of(log.scenario)
    return path, scene, frames(log.events, scene.layout), fleet


def test_trajectories_end_where_the_world_put_the_robots(run):
    _, _, fr, fleet = run
    ids, traj = trajectories(fr)
    assert ids == list(range(10)) and traj.shape == (len(fr), 10)
    assert [int(c) for c in traj[-1]] == [fleet.world.cell_of(r) for r in range(10)]
    steps = np.abs(np.diff(traj, axis=0))
    assert (steps.sum() > 0) and set(np.unique(steps)) <= {0, 1, 30}  # one cell a frame at most, 4-connected


def test_png_of_the_run(run, tmp_path, capsys):
    path, *_ = run
    out = tmp_path / "run.png"
    assert dirac_main(["render", str(path), "--out", str(out)]) == 0
    img = Image.open(out)
    assert img.format == "PNG" and img.size[0] > 500 and img.size[1] > 500
    assert "10 robots" in capsys.readouterr().out


def test_gif_has_one_frame_per_picture_up_to_the_cap(run, tmp_path):
    _, scene, fr, _ = run
    few = fr[::6]
    out, n = render(few, scene, tmp_path / "run.gif")
    assert n == len(few) < MAX_FRAMES
    with Image.open(out) as img:
        assert img.n_frames == n


def test_mp4_needs_ffmpeg(run, tmp_path):
    _, scene, fr, _ = run
    if shutil.which("ffmpeg"):
        out, n = render(fr[:5], scene, tmp_path / "run.mp4")
        assert out.stat().st_size > 0 and n == 5
        probe = subprocess.run(["ffprobe", "-v", "error", "-count_frames", "-select_streams", "v:0",
                                "-show_entries", "stream=nb_read_frames", "-of", "csv=p=0", str(out)],
                               capture_output=True, text=True, timeout=60)
        assert probe.stdout.strip() == "5"  # the video holds every frame
    else:
        with pytest.raises(RenderError, match="ffmpeg"):
            render(fr[:5], scene, tmp_path / "run.mp4")


def test_bad_requests_are_clear_errors(run, tmp_path, capsys):
    path, scene, fr, _ = run
    with pytest.raises(RenderError, match="png, .gif or .mp4"):
        render(fr, scene, tmp_path / "run.jpg")
    with pytest.raises(RenderError, match="no DiRAC events"):
        render([], scene, tmp_path / "run.png")
    junk = tmp_path / "junk.log"
    junk.write_bytes(b"this is not a log" * 100)
    assert dirac_main(["render", str(junk), "--out", str(tmp_path / "x.png")]) == 2
    assert "not an LCM log" in capsys.readouterr().err
    assert not (tmp_path / "x.png").exists()


def test_a_log_without_dirac_traffic_says_so(tmp_path, capsys):
    from dirac.viz.log import LogWriter

    other = tmp_path / "other.log"
    w = LogWriter(other)
    for k in range(5):
        w.write(10.0 * k, "ROBOT_POSE", b"\x01\x02")
    w.close()
    assert dirac_main(["render", str(other), "--out", str(tmp_path / "o.png")]) == 2
    err = capsys.readouterr().err
    assert "no DiRAC messages (5 events on other channels: ROBOT_POSE)" in err
