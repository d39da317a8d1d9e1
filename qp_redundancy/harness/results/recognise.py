"""Which folders are results folders: the marker the tool leaves, the files it writes, the
record that says a folder from before the marker is the tool's, and which command wrote one."""

from __future__ import annotations

import fnmatch
import json
from pathlib import Path

from .locks import MARKER

PREVIOUS = "previous"
"""Inside a results folder: the one it replaced, whole."""

# What the tool writes into a results folder, and nothing else.
_RESULT_FILES = (
    MARKER,
    "benchmark.csv",
    "benchmark.json",
    "summary.json",
    "scenes",
    "metrics.json",
    "summary.md",
    "report.md",
    "per_period.csv",
    "scene.mjb",
    "timeseries_*.csv",
    "*.png",
    "replay.mp4",
    "replay.gif",
    "sweep.csv",
    "sweep.md",
    "sweep.json",
    "points",
    PREVIOUS,
)


# A record larger than this is not read to tell whether the tool wrote it (the tool's are kB).
_RECORD_MAX_BYTES = 64 << 20


def _written_by_the_tool(record: Path) -> bool:
    """Whether ``record`` (a metrics.json or sweep.json) is one the tool wrote: a JSON object
    with the tool's provenance block (its version among it)."""
    try:
        if record.stat().st_size > _RECORD_MAX_BYTES:
            return False
        document = json.loads(record.read_text())
    except (OSError, ValueError, RecursionError):
        return False
    provenance = document.get("provenance") if isinstance(document, dict) else None
    return isinstance(provenance, dict) and "version" in provenance


# The tool's passing files in a results folder: write probes and atomic writes' temporaries.
_PASSING_FILES = (".qp-redundancy-probe-*", ".*.partial.*", *(f".{p}.*" for p in _RESULT_FILES))


def foreign_files(path: Path) -> list[str]:
    """The entries of the results folder ``path`` the tool did not write (sorted): replacing
    the folder would move them to ``previous/``, and the next run drop them."""
    known = (*_RESULT_FILES, *_PASSING_FILES)
    return sorted(e.name for e in path.iterdir() if not any(fnmatch.fnmatchcase(e.name, p) for p in known))


def is_results_folder(path: Path) -> bool:
    """True if ``path`` is a folder this tool created: it holds :data:`MARKER`, or (written by
    an older version, from when results recorded their provenance) a metrics.json or
    sweep.json with the tool's provenance and only files the tool writes. A folder of the
    user's that merely holds such names is not one: it would be replaced, its files moved to
    ``previous/`` and dropped at the next run."""
    path = Path(path)
    if (path / MARKER).is_file():
        return True
    if not path.is_dir():
        return False
    records = [path / name for name in ("metrics.json", "sweep.json") if (path / name).is_file()]
    if not records or not all(_written_by_the_tool(record) for record in records):
        return False
    return all(any(fnmatch.fnmatchcase(entry.name, pattern) for pattern in _RESULT_FILES) for entry in path.iterdir())


# The entries that tell which command wrote a results folder, in the order looked for.
_KIND_ENTRIES = (
    ("run", ("metrics.json",)),
    ("benchmark", ("benchmark.json", "scenes")),
    ("sweep", ("sweep.json", "points")),
)


def results_kind(path: Path) -> str | None:
    """Which command wrote the results folder ``path``: ``"run"``, ``"sweep"`` or
    ``"benchmark"`` (None: nothing in it says, e.g. only the marker)."""
    for kind, entries in _KIND_ENTRIES:
        if any((Path(path) / entry).exists() for entry in entries):
            return kind
    return None
