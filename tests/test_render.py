"""Video and frame rendering of recorded runs (skipped only where no OpenGL backend exists)."""

from __future__ import annotations

import imageio.v3 as iio
import pytest

from qp_redundancy.cli import main
from qp_redundancy.errors import RenderError
from qp_redundancy.harness.render import FrameRenderer, frame_ticks, load_recordings
from tests.helpers import ROOT


@pytest.fixture(scope="module")
def results(tmp_path_factory):
    out = tmp_path_factory.mktemp("render") / "run"
    code = main(
        ["run", str(ROOT / "experiments" / "seed_pinv.yaml"), "--set", "periods=1", "--out", str(out), "--quiet"]
    )
    assert code == 0
    scene, recordings, _ = load_recordings(out)
    try:
        FrameRenderer(scene, 64, 48, (recordings[0].desired[0], recordings[0].desired[-1]))
    except RenderError as exc:
        pytest.skip(f"no OpenGL backend here: {exc}")
    return out


def test_video_has_a_frame_per_25th_of_a_second_of_each_run(results) -> None:
    out = results / "replay.mp4"
    assert main(["render", str(results), "--out", str(out)]) == 0
    _, recordings, _ = load_recordings(results)
    expected = sum(len(frame_ticks(r)) for r in recordings)
    assert expected == 2 * 76  # 3.01 s at 25 frames per second, two controllers one after another
    frames = iio.imread(out)
    assert frames.shape == (expected, 480, 640, 3)
    assert frames.std() > 10  # a picture, not a blank frame


def test_side_by_side_gif_and_a_frame(results) -> None:
    gif = results / "replay.gif"
    assert main(["render", str(results), "--gif", "--side-by-side", "--seconds", "1", "--out", str(gif)]) == 0
    frames = iio.imread(gif)
    assert frames.shape[0] == 13 and frames.shape[2] == 640  # 12 per second, 0..1 s; two panes of 320
    png = results / "frame.png"
    assert main(["render", str(results), "--frame", "1.0", "--out", str(png)]) == 0
    assert iio.imread(png).shape == (360, 960, 3)


def test_render_errors_are_one_line(tmp_path, capsys) -> None:
    assert main(["render", str(tmp_path)]) == 2
    assert "no metrics.json" in capsys.readouterr().err


def test_replay_says_plainly_when_there_is_no_display(results, capsys, monkeypatch) -> None:
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    assert main(["replay", str(results)]) == 1
    assert "no display here" in capsys.readouterr().err


def test_run_with_render_fails_before_simulating_when_no_gl_context(tmp_path, monkeypatch, capsys) -> None:
    from qp_redundancy.cli import main
    from qp_redundancy.harness import render, runner

    def no_context(*args, **kwargs):
        raise RenderError("no OpenGL backend for offscreen rendering (test)")

    def never(*args, **kwargs):
        raise AssertionError("simulated although rendering was impossible")

    monkeypatch.setattr(render, "check_rendering", no_context)
    monkeypatch.setattr(runner, "run_experiment", never)
    assert main(["run", "compare", "--set", "periods=1", "--render", "--out", str(tmp_path / "o")]) == 1
    assert "no OpenGL backend" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()
