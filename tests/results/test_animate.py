"""flexbase animate: a GIF for a planar and for a spatial run (frame count, not blank), a PNG still, clear errors."""

import json
import shutil

import numpy as np
import pytest
from PIL import Image

from flexbase import cli
from flexbase.loop.scenario import load_scenario
from flexbase.loop.simulate import simulate
from flexbase.results.animate import sample_indices
from flexbase.results.io import write_run


@pytest.fixture(scope="module", params=["paper-slow", "flex7-line"])
def run_dir(request, tmp_path_factory):
    """A short run (1 s path, 0.2 s settle) of a planar and of a spatial shipped scenario."""
    scenario = load_scenario(request.param).replace(duration=1.0, settle=0.2)
    out = tmp_path_factory.mktemp(request.param)
    result = simulate(scenario, compiled=False)
    assert result.completed, result.message
    write_run(result, out, plots=False)
    return out


def _frames(path):
    with Image.open(path) as im:
        count = im.n_frames
        frames = []
        for i in (0, count - 1):
            im.seek(i)
            frames.append(np.asarray(im.convert("RGB")))
    return count, frames


def test_cli_gif_has_one_frame_per_step_is_drawn_and_a_still(run_dir, capsys):
    """One GIF per run (drawing it is the slow part): the CLI's default file at the default 15 frames/s."""
    assert cli.main(["animate", str(run_dir)]) == 0
    out, err = capsys.readouterr()
    frames = int(out.split("(")[1].split()[0])
    assert (
        err.strip().splitlines()[-1].startswith(f"animate animation.gif: {frames}/{frames} done")
    )  # progress on stderr
    count, (first, last) = _frames(run_dir / "animation.gif")
    assert frames == count == 19  # 1.2 s of simulated time at 15 frames/s, both ends included
    t = np.linspace(0.0, 1.2, 1201)  # the run's samples at 1 kHz
    assert len(sample_indices(t, 10.0)) == 13 and len(sample_indices(t, 15.0, max_frames=5)) == 5
    for frame in (first, last):
        colours = np.unique(frame.reshape(-1, 3), axis=0)
        assert len(colours) > 8  # arm, base, path and axes, not a blank canvas
        assert (frame.std(axis=2) > 30).mean() > 0.002  # coloured (arm, base) pixels, not only grey
    assert np.abs(first.astype(int) - last).sum() > 0  # the arm moved
    assert cli.main(["animate", str(run_dir), "--at", "0.5"]) == 0
    with Image.open(run_dir / "still-0.5s.png") as im:
        assert np.asarray(im.convert("L")).std() > 5


def test_summary_names_the_robot(run_dir):
    robot = json.loads((run_dir / "summary.json").read_text())["robot"]
    assert robot == "paper-3r" or robot.endswith("flex7.toml")


@pytest.mark.parametrize("args, expected", [
    (["--at", "99"], "--at: must lie in the run's time span"),
    (["--out", "x.avi"], "--out: an animation must end in .gif or .mp4"),
    (["--at", "0.1", "--out", "x.gif"], "--out: a still (--at) must end in .png"),
])
def test_bad_animate_arguments_fail_with_one_line(run_dir, capsys, args, expected):
    assert cli.main(["animate", str(run_dir), *args]) == 2
    err = capsys.readouterr().err.strip()
    assert expected in err and len(err.splitlines()) == 1


def test_mp4_without_ffmpeg_is_a_clear_error(run_dir, tmp_path, capsys):
    if shutil.which("ffmpeg"):
        pytest.skip("ffmpeg is installed here")
    assert cli.main(["animate", str(run_dir), "--out", str(tmp_path / "run.mp4")]) == 2
    assert "ffmpeg" in capsys.readouterr().err


def test_folder_without_a_run_is_refused(tmp_path, capsys):
    assert cli.main(["animate", str(tmp_path)]) == 2
    assert "RESULT_DIR" in capsys.readouterr().err


def _tiny_run(folder):
    """A paper-3r result folder written here (not by flexbase run): 3 samples, one frame to draw."""
    folder.mkdir()
    (folder / "summary.json").write_text('{"robot": "paper-3r", "scenario": "s"}')
    (folder / "timeseries.csv").write_text("t,xi_1,q_1,q_2,q_3,tip_x,tip_y,tip_des_x,tip_des_y\n" + "".join(
        f"{t},0.001,0,0.5,0.5,0.7,0.3,0.7,0.3\n" for t in (0.0, 0.001, 0.002)))
    return folder


@pytest.mark.parametrize("args, name", [([], "a.gif"), (["--at", "0.001"], "a.png")])
def test_a_full_disk_leaves_the_earlier_file_and_says_so_in_one_line(tmp_path, capsys, monkeypatch, args, name):
    """The GIF (Pillow) and the still (matplotlib, through Pillow) on a disk that fills up while the file is written:
    exit 2, one line naming the file, the earlier file unchanged, no temporary file left."""
    import errno
    import os

    from flexbase.results import store

    run = _tiny_run(tmp_path / "run")
    out = tmp_path / name
    out.write_bytes(b"an earlier file")

    def full(self, fp, *rest, **kwargs):
        with open(fp, "wb") as fh:
            fh.write(b"half a file")
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(Image.Image, "save", full)
    assert cli.main(["animate", str(run), "--out", str(out), *args]) == 2
    err = capsys.readouterr().err.strip().splitlines()[-1]
    assert err == f"flexbase: error: --out: cannot write {out}: No space left on device"
    assert out.read_bytes() == b"an earlier file"
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(store.TMP)]


def test_ffmpeg_failing_is_one_line_and_leaves_no_partial_file(tmp_path, capsys, monkeypatch):
    """An MP4 whose ffmpeg fails (e.g. on a full disk; ffmpeg is stood in for by a writer that fails as matplotlib's
    does: CalledProcessError with ffmpeg's stderr): exit 2, one line with ffmpeg's last line, no partial file."""
    import subprocess

    from matplotlib import animation

    from flexbase.results import animate as animate_module
    from flexbase.results import store

    class FailingFFMpeg(animation.PillowWriter):
        def finish(self):
            with open(self.outfile, "wb") as fh:
                fh.write(b"half a movie")
            raise subprocess.CalledProcessError(1, ["ffmpeg"], "", "frame=1\nav_interleaved_write_frame(): No space "
                                                "left on device\n")

    monkeypatch.setattr(animate_module.shutil, "which", lambda name: "/usr/bin/ffmpeg")
    monkeypatch.setattr(animation, "FFMpegWriter", FailingFFMpeg)
    run, out = _tiny_run(tmp_path / "run"), tmp_path / "a.mp4"
    assert cli.main(["animate", str(run), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()[-1]
    assert err == (f"flexbase: error: --out: cannot write {out}: ffmpeg failed (exit status 1): "
                   "av_interleaved_write_frame(): No space left on device")
    assert not out.exists() and not [p for p in tmp_path.iterdir() if p.name.startswith(store.TMP)]
