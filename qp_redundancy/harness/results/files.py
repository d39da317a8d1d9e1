"""Files of a results folder: atomic writes, the staged folder swapped in whole, and the
per-tick CSV (one writer, one reader, shared by reports and rendering)."""

from __future__ import annotations

import csv
import io
import json
import math
import os
import tempfile
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np

from ...control.simulate import RunLog
from ...errors import ResultsError
from .folders import commit_folder
from .permissions import keep_mode


def _named(exc: OSError, path: Path, temporary: Path) -> OSError:
    """``exc`` naming ``path``, the file the user asked for, where it names no file (a disk
    that fills inside a library's write) or the temporary one beside it."""
    if exc.filename is None or Path(exc.filename) == temporary:
        return OSError(exc.errno, exc.strerror or str(exc), str(path))
    return exc


def write_atomic(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` through a temporary file in the same folder and a rename;
    the file keeps the mode it had (a new one gets the umask's)."""
    path = Path(path)
    if path.is_dir():
        raise ResultsError(f"{path}: is a folder; expected a file name")
    path.parent.mkdir(parents=True, exist_ok=True)
    handle, temporary = tempfile.mkstemp(prefix=f".{path.name}.", dir=path.parent)
    try:
        with os.fdopen(handle, "w") as stream:
            stream.write(text)
        keep_mode(Path(temporary), path)
        os.replace(temporary, path)
    except OSError as exc:
        Path(temporary).unlink(missing_ok=True)
        raise _named(exc, path, Path(temporary)) from None
    except BaseException:
        Path(temporary).unlink(missing_ok=True)
        raise


def finite_or_none(value: Any) -> Any:
    """``value`` with every non-finite float (NaN, +-inf) replaced by None, at any depth."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {k: finite_or_none(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [finite_or_none(v) for v in value]
    return value


def json_text(document: Any, indent: int | None = 2) -> str:
    """Strict JSON: a non-finite number is written as null, never as NaN or Infinity."""
    return json.dumps(finite_or_none(document), indent=indent, allow_nan=False, default=str)


@contextmanager
def atomic_path(path: Path) -> Iterator[Path]:
    """A temporary path beside ``path`` to write to; renamed onto ``path`` on success, removed
    on failure (or Ctrl-C, SIGTERM), so a reader never sees a half-written file."""
    path = Path(path)
    if path.is_dir():
        raise ResultsError(f"{path}: is a folder; expected a file name")
    path.parent.mkdir(parents=True, exist_ok=True)
    temporary = path.with_name(f".{path.stem}.partial{path.suffix}")
    try:
        yield temporary
        keep_mode(temporary, path)
        os.replace(temporary, path)
    except OSError as exc:
        temporary.unlink(missing_ok=True)
        raise _named(exc, path, temporary) from None
    except BaseException:
        temporary.unlink(missing_ok=True)
        raise


def write_folder(out_dir: Path, fill: Callable[[Path], None]) -> None:
    """Let ``fill`` write a folder's contents into a staging folder beside ``out_dir``, then
    commit it in one step (see :func:`~.folders.commit_folder`)."""
    commit_folder(out_dir, fill)


def timeseries_header(log: RunLog) -> list[str]:
    """The column names of a run's time series (SI units)."""
    scene = log.scene
    arm = [scene.geom_name(g) for g in scene.arm_geom_ids]
    header = ["t"] + [f"q{i + 1}" for i in range(scene.nv)] + [f"qdot{i + 1}" for i in range(scene.nv)]
    header += [f"pd_{a}" for a in "xyz"] + [f"p_{a}" for a in "xyz"]
    header += [f"dist_{g}_{o}" for o in scene.obstacle_ids for g in arm]
    header += [f"margin{i + 1}" for i in range(scene.nv)] + ["compute_us"]
    header += [f"pos_{o}_{a}" for o in scene.obstacle_ids for a in "xyz"]
    return header


def timeseries_table(log: RunLog, rows: slice = slice(None)) -> np.ndarray:
    """Ticks ``rows`` of the run's records as one (ticks x columns) array, in
    :func:`timeseries_header`'s order."""
    distances = log.distances[rows].transpose(0, 2, 1)  # obstacle-major
    return np.column_stack(
        [
            log.time[rows],
            log.q[rows],
            log.qdot[rows],
            log.desired[rows],
            log.actual[rows],
            distances.reshape(len(distances), -1),
            log.limit_margin[rows],
            log.compute_us[rows],
            log.obstacle_positions[rows].reshape(len(distances), -1),
        ]
    )


# Rows formatted per chunk: the whole table is never copied at once (20101 ticks are 8 MB).
CHUNK_TICKS = 1024


def write_timeseries(path: Path, log: RunLog) -> None:
    """Write the per-tick records of a run as CSV, one column per quantity (SI units).

    Every number is written with 9 significant digits (``%.9g``) and every line ends in CRLF,
    as Python's csv module writes them; numpy formats the rows straight into the file, so no
    text of the whole table is ever held in memory.
    """
    with atomic_path(Path(path)) as temporary, temporary.open("w", newline="") as stream:
        stream.write(",".join(timeseries_header(log)) + "\r\n")
        for start in range(0, log.ticks, CHUNK_TICKS):
            rows = slice(start, start + CHUNK_TICKS)
            np.savetxt(stream, timeseries_table(log, rows), fmt="%.9g", delimiter=",", newline="\r\n")


def timeseries_csv(log: RunLog) -> str:
    """The text :func:`write_timeseries` writes, built with Python's csv module (kept as the
    definition the numpy writer is checked against)."""
    buffer = io.StringIO()
    writer = csv.writer(buffer)
    writer.writerow(timeseries_header(log))
    writer.writerows([[f"{v:.9g}" for v in row] for row in timeseries_table(log)])
    return buffer.getvalue()


def read_timeseries(path: Path) -> dict[str, np.ndarray]:
    """The columns of a CSV written by :func:`timeseries_csv`, by header name.

    Raises:
        ResultsError: the file is missing, empty or not numeric.
    """
    try:
        with Path(path).open() as stream:
            rows = list(csv.reader(stream))
        header, values = rows[0], np.array(rows[1:], dtype=float)
    except (OSError, IndexError, ValueError) as exc:
        raise ResultsError(f"{path}: not a readable time series ({type(exc).__name__})") from None
    if values.ndim != 2 or values.shape[0] == 0 or values.shape[1] != len(header):
        raise ResultsError(f"{path}: the time series holds no complete rows")
    return {name: values[:, i] for i, name in enumerate(header)}
