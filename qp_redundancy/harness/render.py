"""Replays of recorded runs: an MP4 (or GIF) from MuJoCo's offscreen renderer, or the
interactive viewer."""

from __future__ import annotations

import json
import math
import os
import time
import warnings
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import mujoco
import numpy as np

from .. import _gl
from ..control.scene import Scene
from ..errors import ConfigError, RenderError, ResultsError, SceneError, one_line
from .config.experiment import experiment_from_dict
from .config.trajectory import first_point
from .progress import Progress
from .results.files import atomic_path, read_timeseries
from .results.folders import check_render_out
from .results.run_folder import SCENE_FILE
from .runner import build_scene, build_trajectory

FPS = 25
TRACE_TICKS = 200  # ticks of end-effector trace drawn behind the arm
TRACE_STRIDE = 4  # one trace segment per this many ticks


@dataclass
class Recording:
    """One controller's recorded run, as needed for a replay."""

    name: str
    time: np.ndarray
    q: np.ndarray
    desired: np.ndarray
    actual: np.ndarray
    clearance: np.ndarray
    obstacle_positions: dict[str, np.ndarray]


def _read_run(results: Path) -> tuple[dict[str, Any], list[str]]:
    """(config, controller names) of a run folder's metrics.json.

    Raises:
        ResultsError: no metrics.json, or one that is damaged or from another version.
    """
    metrics_path = results / "metrics.json"
    if not metrics_path.is_file():
        raise ResultsError(f"{results}: no metrics.json; not a folder written by `qp-redundancy run`")
    try:
        document = json.loads(metrics_path.read_text())
        config, names = document["config"], list(document["controllers"])
        if not isinstance(config, dict) or not isinstance(config.get("trajectory"), dict) or not names:
            raise TypeError
    except (ValueError, KeyError, TypeError, IndexError, UnicodeDecodeError, RecursionError):
        raise ResultsError(
            f"{metrics_path}: damaged or written by another version (expected config and controllers)"
        ) from None
    return config, [str(n) for n in names]


def _scene_of(results: Path, experiment: Any) -> Scene:
    """The scene the run used: its compiled copy in the folder (scene.mjb), obstacles as
    configured; for folders written before that copy existed, the model the configuration
    names, as it is now."""
    stored = results / SCENE_FILE
    if not stored.is_file():
        return build_scene(experiment)
    try:
        scene = Scene.load(stored, experiment.robot, experiment.obstacles, first_point(experiment.trajectory))
    except (SceneError, ConfigError) as exc:
        if str(exc).startswith("cannot read scene"):  # the file itself is damaged
            raise ResultsError(str(exc)) from None
        raise ResultsError(f"{stored}: does not fit the recorded configuration ({exc})") from None
    return scene


def load_recordings(results: Path, controllers: Sequence[str] | None = None) -> tuple[Scene, list[Recording], dict]:
    """The scene (as the run had it) and the recordings of a results folder.

    Raises:
        ResultsError: the folder, its metrics.json or a time series is missing or damaged.
    """
    results = Path(results)
    config, names = _read_run(results)
    if controllers:
        unknown = [c for c in controllers if c not in names]
        if unknown:
            raise ResultsError(f"{results}: no controller {', '.join(unknown)} (has: {', '.join(names)})")
        twice = sorted({c for c in controllers if list(controllers).count(c) > 1})
        if twice:
            raise ConfigError("qp-redundancy render", "argument --controller", f"{', '.join(twice)} given twice")
        names = list(controllers)
    if isinstance(config.get("robot"), dict):  # recorded before the robot's model stood alone
        config.pop("scene", None)
    try:
        experiment = experiment_from_dict(config, str(results / "metrics.json"), results)
    except ConfigError as exc:
        raise ResultsError(f"{results}: the recorded configuration no longer loads: {exc}") from None
    scene = _scene_of(results, experiment)
    config = {**config, "_path": build_trajectory(experiment, scene).polyline()}
    recordings = []
    for name in names:
        path = results / f"timeseries_{name}.csv"
        columns = read_timeseries(path)

        def pick(keys: list[str], columns: dict[str, np.ndarray] = columns) -> np.ndarray:
            return np.column_stack([columns[k] for k in keys])

        distances = [k for k in columns if k.startswith("dist_")]
        joints = [k for k in columns if k.startswith("q") and k[1:].isdigit()]
        try:
            recordings.append(
                Recording(
                    name,
                    columns["t"],
                    pick(joints),
                    pick(["pd_x", "pd_y", "pd_z"]),
                    pick(["p_x", "p_y", "p_z"]),
                    pick(distances).min(axis=1) if distances else np.full(len(columns["t"]), np.inf),
                    {o: pick([f"pos_{o}_{a}" for a in "xyz"]) for o in scene.obstacle_ids if f"pos_{o}_x" in columns},
                )
            )
        except (KeyError, ValueError) as exc:
            raise ResultsError(f"{path}: lacks the columns a replay needs ({exc})") from None
        if recordings[-1].q.shape[1] != scene.nv:
            raise ResultsError(f"{path}: holds {recordings[-1].q.shape[1]} joints, the scene has {scene.nv}")
    return scene, recordings, config


def check_rendering(scene: Scene) -> None:
    """Raise RenderError now if no offscreen OpenGL context can be made, so that a run asked
    to render fails before it simulates, not after."""
    FrameRenderer(scene, 16, 16, np.zeros((2, 3))).renderer.close()


def _camera() -> mujoco.MjvCamera:
    camera = mujoco.MjvCamera()
    camera.type = mujoco.mjtCamera.mjCAMERA_FREE
    # A three-quarter view from in front of the arm, above and to the side of the line: the
    # links' heights, the cylinders and the line all show, and the elbow's way round the red
    # cylinder (what separates the controllers) is in plain sight.
    camera.lookat[:] = (0.35, 0.0, 0.2)
    camera.distance, camera.azimuth, camera.elevation = 1.7, 205.0, -45.0
    return camera


def _add_segment(
    scene: mujoco.MjvScene, start: np.ndarray, end: np.ndarray, width: float, rgba: tuple[float, ...]
) -> None:
    if scene.ngeom >= scene.maxgeom:
        return
    geom = scene.geoms[scene.ngeom]
    mujoco.mjv_initGeom(
        geom, mujoco.mjtGeom.mjGEOM_CAPSULE, np.zeros(3), np.zeros(3), np.eye(3).ravel(), np.asarray(rgba, np.float32)
    )
    mujoco.mjv_connector(geom, mujoco.mjtGeom.mjGEOM_CAPSULE, width, np.asarray(start, float), np.asarray(end, float))
    scene.ngeom += 1


def _caption(frame: np.ndarray, lines: list[str]) -> np.ndarray:
    """``lines`` written in the top-left corner, the font shrunk until the longest line fits
    inside the frame (side-by-side panels are narrow)."""
    from PIL import Image, ImageDraw, ImageFont

    image = Image.fromarray(frame)
    draw = ImageDraw.Draw(image)
    height, width = frame.shape[:2]
    size = max(12, height // 30)
    font = ImageFont.load_default(size=size)
    while size > 8 and max(draw.textlength(line, font=font) for line in lines) > width - 12:
        size -= 1
        font = ImageFont.load_default(size=size)
    y = 6
    for line in lines:
        draw.text((6, y), line, fill=(255, 255, 255), font=font, stroke_width=2, stroke_fill=(0, 0, 0))
        y += int(size * 1.25)
    return np.asarray(image)


class FrameRenderer:
    """Frames of one recording: the arm, the obstacles where they were, the reference path
    (a polyline of points, m), the end effector's trace and a caption with time, tracking
    error and clearance (with obstacles)."""

    def __init__(self, scene: Scene, width: int, height: int, line: np.ndarray):
        if _gl.PROBLEM is not None:
            raise RenderError(f"cannot render: {_gl.PROBLEM}; set MUJOCO_GL=egl (the default when headless)")
        try:
            with warnings.catch_warnings():  # GLFW warns on stderr before it fails (no display)
                warnings.simplefilter("ignore")
                self.renderer = mujoco.Renderer(scene.model, height, width)
        except Exception as exc:  # no EGL / OSMesa / GLFW context
            reason = one_line(exc, 200)
            raise RenderError(
                f"no OpenGL backend for offscreen rendering ({type(exc).__name__}: {reason}); "
                "set MUJOCO_GL=egl (needs libEGL, e.g. the libegl1 package)"
            ) from None
        self.scene, self.data, self.line = scene, mujoco.MjData(scene.model), line
        self.camera = _camera()
        self.options = mujoco.MjvOption()
        self.options.geomgroup[3] = 1  # the arm's collision geoms are what there is to see

    def frame(self, recording: Recording, tick: int, trace_from: int) -> np.ndarray:
        for name, positions in recording.obstacle_positions.items():
            self.scene.move_obstacle(name, positions[tick])
        self.data.qpos[:] = recording.q[tick]
        mujoco.mj_forward(self.scene.model, self.data)
        self.renderer.update_scene(self.data, self.camera, self.options)
        view = self.renderer.scene
        # Software OpenGL is the common case headless: shadows and reflections cost most.
        view.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = 0
        view.flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = 0
        for a, b in zip(self.line[:-1], self.line[1:]):
            _add_segment(view, a, b, 0.006, (1.0, 0.85, 0.1, 1.0))
        trace = recording.actual[trace_from : tick + 1 : TRACE_STRIDE]
        for a, b in zip(trace[:-1], trace[1:]):
            _add_segment(view, a, b, 0.0035, (0.1, 0.6, 1.0, 1.0))
        image = self.renderer.render()
        error = np.linalg.norm(recording.desired[tick] - recording.actual[tick]) * 1e3
        return _caption(
            image,
            [
                recording.name,
                f"t = {recording.time[tick]:5.2f} s",
                f"error {error:6.3f} mm",
                *([f"clearance {recording.clearance[tick] * 100:5.2f} cm"] if self.scene.obstacle_ids else []),
            ],
        )


def _painter(
    results: Path, controllers: Sequence[str] | None, width: int, height: int, split: bool = False
) -> tuple[FrameRenderer, list[Recording]]:
    """The renderer for a results folder (its scene and reference path) and its recordings;
    with ``split`` the width is shared out between the recordings, side by side."""
    scene, recordings, config = load_recordings(results, controllers)
    line = np.asarray(config["_path"], dtype=float)
    if split:  # panels share the width, but none narrower than half of it (captions stay legible)
        width = max(width // 2, width // len(recordings))
    return FrameRenderer(scene, width, height, line), recordings


def frame_ticks(recording: Recording, fps: int = FPS, max_seconds: float | None = None) -> list[int]:
    """Ticks shown at ``fps`` frames per second of simulated time."""
    dt = recording.time[1] - recording.time[0] if len(recording.time) > 1 else 1.0 / fps
    step = max(1, int(round(1.0 / (fps * dt))))
    ticks = list(range(0, len(recording.time), step))
    if max_seconds is not None:
        ticks = [t for t in ticks if recording.time[t] <= max_seconds + 1e-9]
    return ticks


def render_video(
    results: Path,
    out: Path | None = None,
    controllers: Sequence[str] | None = None,
    gif: bool = False,
    side_by_side: bool = False,
    width: int = 640,
    height: int = 480,
    max_seconds: float | None = None,
    progress: Progress | None = None,
) -> Path:
    """Write the replay of ``results`` (every controller one after another, or side by side)
    to ``out`` (default RESULTS/replay.mp4 or replay.gif), showing ``progress`` frame by
    frame; returns the path written."""
    import imageio.v2 as imageio

    painter, recordings = _painter(results, controllers, width, height, split=side_by_side)
    out = check_render_out(out, results, "gif" if gif else "mp4")
    if max_seconds is not None and not (math.isfinite(max_seconds) and max_seconds > 0):
        raise ConfigError("<arguments>", "max_seconds", f"expected a positive number of seconds, got {max_seconds!r}")
    fps = 12 if gif else FPS
    options = (
        {"duration": 1000.0 / fps, "loop": 0}
        if gif
        else {"fps": fps, "codec": "libx264", "quality": 7, "macro_block_size": 8}
    )
    with atomic_path(out) as temporary:
        writer = imageio.get_writer(temporary, **options)
        try:
            _write_frames(writer, painter, recordings, fps, side_by_side, max_seconds, progress or Progress(False))
        finally:
            writer.close()
    return out


def _write_frames(
    writer: Any,
    painter: FrameRenderer,
    recordings: list[Recording],
    fps: int,
    side_by_side: bool,
    max_seconds: float | None,
    progress: Progress,
) -> None:
    """Append every frame of the replay to ``writer``."""
    if side_by_side:
        ticks = frame_ticks(recordings[0], fps, max_seconds)
        progress.start("rendering " + ", ".join(r.name for r in recordings), len(ticks), "frame")
        for done, tick in enumerate(ticks, start=1):
            frames = [painter.frame(r, min(tick, len(r.time) - 1), max(0, tick - TRACE_TICKS)) for r in recordings]
            writer.append_data(np.hstack(frames))
            progress.update(done)
        progress.finish()
    else:
        for recording in recordings:
            ticks = frame_ticks(recording, fps, max_seconds)
            progress.start(f"rendering {recording.name}", len(ticks), "frame")
            for done, tick in enumerate(ticks, start=1):
                writer.append_data(painter.frame(recording, tick, max(0, tick - TRACE_TICKS)))
                progress.update(done)
            progress.finish()


def render_frame(
    results: Path,
    out: Path | None,
    at: float,
    controllers: Sequence[str] | None = None,
    width: int = 480,
    height: int = 360,
) -> Path:
    """A PNG of the instant ``at`` (s), the controllers side by side."""
    from PIL import Image

    if not math.isfinite(at) or at < 0:
        raise ConfigError("<arguments>", "at", f"expected a finite time >= 0 s, got {at!r}")
    out = check_render_out(out, results, "png")
    painter, recordings = _painter(results, controllers, width, height)
    end = max(float(r.time[-1]) for r in recordings)
    if at > end + 1e-9:
        raise ConfigError(
            "qp-redundancy render", "argument --frame", f"expected a time within the run (0 to {end:g} s), got {at:g}"
        )
    frames = []
    for recording in recordings:
        tick = int(np.clip(np.searchsorted(recording.time, at - 1e-9), 0, len(recording.time) - 1))
        frames.append(painter.frame(recording, tick, max(0, tick - TRACE_TICKS)))
    with atomic_path(out) as temporary:
        Image.fromarray(np.hstack(frames)).save(temporary, format="PNG")
    return out


def has_display() -> bool:
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def replay(results: Path, controller: str | None = None, speed: float = 1.0) -> None:
    """Play a recorded run in MuJoCo's interactive viewer (needs a display); the folder is
    read first, so that bad input is named as such wherever the command runs."""
    scene, recordings, _ = load_recordings(results, [controller] if controller else None)
    if not has_display():
        raise RenderError(
            "no display here (DISPLAY and WAYLAND_DISPLAY are unset): the viewer needs a desktop "
            "session; `qp-redundancy render` writes a video instead"
        )
    import mujoco.viewer

    data = mujoco.MjData(scene.model)
    with mujoco.viewer.launch_passive(scene.model, data) as viewer:
        for recording in recordings:
            dt = recording.time[1] - recording.time[0]
            for tick in range(len(recording.time)):
                if not viewer.is_running():
                    return
                start = time.perf_counter()
                for name, positions in recording.obstacle_positions.items():
                    scene.move_obstacle(name, positions[tick])
                data.qpos[:] = recording.q[tick]
                mujoco.mj_forward(scene.model, data)
                viewer.sync()
                time.sleep(max(0.0, dt / speed - (time.perf_counter() - start)))
