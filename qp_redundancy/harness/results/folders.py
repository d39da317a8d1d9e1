"""Where results may be written: the one rule every command that writes a folder follows.

The tool writes only into a folder that does not exist yet, an empty one, or one it created
itself (a *results folder*, marked by the file :data:`MARKER`). Anything else (a folder of
thesis chapters, the experiments, the working folder, ``/``) is refused with one line and
exit status 2 before any work starts, and nothing in it is touched.

A finished run is committed by :func:`commit_folder`: its files are written into a staging
folder beside the target, then moved into place under a lock on the parent folder, with
SIGINT and SIGTERM held back until the move is done. A results folder that is replaced is
kept whole as ``previous/`` inside the new one (the run before it is dropped), so a re-run
never loses the last results and two runs committing to one folder never lose either.
"""

from __future__ import annotations

import contextlib
import ctypes
import os
import shutil
import tempfile
from collections.abc import Callable, Iterable, Iterator
from pathlib import Path

from ...errors import ConfigError, ResultsError, one_line
from .locks import IN_USE, MARKER, held, held_signals, hold, locked, release, written_at_or_above, written_elsewhere
from .permissions import apply_umask, write_problem
from .recognise import PREVIOUS, foreign_files, is_results_folder, results_kind

NAME_MAX_CHARS = 100
_NAME_CHARS = frozenset("abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789_-.+=")


def check_plain_name(name: object, source: str, key: str) -> str:
    """``name`` if it can be a file or folder name as it stands: 1 to 100 characters out of
    letters, digits and ``_ - . + =``, not starting with a dot (so never ``.``, ``..``, a
    path or a hidden file).

    Raises:
        ConfigError: anything else, naming ``source`` and ``key``.
    """
    text = str(name)
    if not text or len(text) > NAME_MAX_CHARS or text.startswith(".") or not set(text) <= _NAME_CHARS:
        raise ConfigError(
            source,
            key,
            f"expected a plain name (1 to {NAME_MAX_CHARS} letters, digits or _-.+=, not starting with '.'), "
            f"got {text!r}",
        )
    return text


def _first_names(names: list[str]) -> str:
    """The first three of ``names``, and ``...`` where there are more."""
    return ", ".join(names[:3]) + (", ..." if len(names) > 3 else "")


def _describe(path: Path) -> str:
    entries = sorted(p.name for p in path.iterdir())
    return f"{len(entries)} entries: {_first_names(entries)}"


# The longest folder name --out may give: 255 bytes less the staging folder's affixes.
MAX_NAME_BYTES = 200


def check_new_names(path: Path, what: str) -> None:
    """ResultsError if a name ``path`` would create (its last part, and its parents that do
    not exist yet) is longer than :data:`MAX_NAME_BYTES`: the file system refuses such names
    only when the results are written."""
    for part in (path, *path.parents):
        if len(part.name.encode()) > MAX_NAME_BYTES:
            raise ResultsError(
                f"{path.parent}: the {what} name {one_line(part.name, 40)!r} is longer than {MAX_NAME_BYTES} bytes"
            )
        try:
            if part.parent.exists():
                return
        except OSError:  # a parent's own name is too long for the system to look up
            continue


def check_output_folder(path: Path, inputs: Iterable[str | Path] = (), kind: str | None = None) -> Path:
    """Check, before any work, that results may be written to ``path``; returns it.

    Allowed: a path that does not exist (its parent is created), an empty folder, or a
    results folder (replaced whole, the old one kept in ``previous/``). Refused: a file, a
    folder holding anything else, the working folder or one of its parents, and a folder
    holding one of the files the command reads, ``inputs`` (the configuration, the model,
    a plugin): replacing the folder would move it to ``previous/`` and the next run drop it.
    ``kind`` (``"sweep"``, ``"benchmark"``): the command writes in place, so a folder of its
    own kind, reused as it is, may hold its inputs.

    Raises:
        ResultsError: one line naming the folder and why.
    """
    path = Path(os.path.normpath(path))  # "a/../out" is "out", whether or not "a" exists
    absolute = Path(os.path.abspath(path))
    check_new_names(absolute, "folder")
    cwd = Path.cwd()
    if absolute == cwd or absolute in cwd.parents:
        raise ResultsError(f"{path}: refusing to write results over the working folder or one of its parents")
    if path.is_symlink():  # results replace the folder whole: the link, not its target, would go
        raise ResultsError(f"{path}: is a symbolic link; give --out a new or empty folder, not a link")
    if path.exists() and not path.is_dir():
        raise ResultsError(f"{path}: exists and is not a folder; give --out a new or empty folder")
    replaced = path.is_dir() and not (kind is not None and results_kind(path) in (None, kind))
    if replaced:
        real = Path(os.path.realpath(path))
        for given in inputs:
            item = Path(os.path.realpath(given))
            if item.is_file() and real in item.parents:
                raise ResultsError(
                    f"{path}: holds {item.relative_to(real)}, which this command reads (a re-run would move it to "
                    "previous/, the next one drop it); give --out another folder"
                )
    if replaced and is_results_folder(path) and (names := foreign_files(path)):
        raise ResultsError(
            f"{path}: a results folder that also holds files the tool did not write ({_first_names(names)}); "
            "a re-run would move them to previous/, the next one drop them; nothing was written; move them or "
            "give --out another folder"
        )
    if path.is_dir() and written_elsewhere(path):
        raise ResultsError(f"{path}: {IN_USE}")
    # Inside another results folder it would be moved with it, whole, at that folder's next
    # re-run (and dropped at the one after), and a sweep writing there would go on elsewhere.
    for ancestor in absolute.parents:
        if (ancestor / MARKER).is_file():
            raise ResultsError(
                f"{path}: inside the results folder {ancestor}, which a re-run replaces whole; "
                "give --out another folder"
            )
    if path.is_dir() and not is_results_folder(path) and any(path.iterdir()):
        raise ResultsError(
            f"{path}: not empty and not a results folder ({_describe(path)}); nothing was written; "
            "give --out a new or empty folder"
        )
    parent = absolute.parent
    for ancestor in (parent, *parent.parents):
        if ancestor.exists():
            if not ancestor.is_dir():
                raise ResultsError(f"{path}: {ancestor} is a file, not a folder")
            if not os.access(ancestor, os.W_OK | os.X_OK) and not parent.exists():
                raise ResultsError(f"{path}: cannot create folders in {ancestor} (permission denied)")
            break
    if parent.exists() and not os.access(parent, os.W_OK | os.X_OK):
        raise ResultsError(f"{path}: cannot write in {parent} (permission denied)")
    # Results are staged in a sibling folder named after the target and then swapped in:
    # leave room for that name, and try both places for real (permissions are not all a
    # mode bit says: read-only mounts, immutable folders, quotas).
    for place in (parent, absolute):
        problem = write_problem(place) if place.is_dir() else None
        if problem is not None:
            raise ResultsError(f"{path}: cannot write in {place} ({problem})")
    return path


@contextlib.contextmanager
def writing_in(path: Path, kind: str | None = None) -> Iterator[Path]:
    """The block during which this process writes into the results folder ``path`` in place
    (a sweep's or benchmark's points, then its tables); yields the folder.

    First the checks of :func:`check_output_folder`; then, under the lock on the parent folder
    that :func:`commit_folder` takes too: with ``kind`` (``"sweep"``, ``"benchmark"``), a
    results folder another command wrote (a run's, say) is replaced as :func:`commit_folder`
    replaces one (its content, whole, to ``previous/``, the one before dropped), the folder and
    its marker are made, and the marker is locked for the block. Every other command refuses
    the folder meanwhile ("in use"), and a run that finishes meanwhile keeps its results beside
    it, so no folder mixes two commands' files. Blocks of one process nest (the tables written
    inside the block of the points take no second lock).

    Raises:
        ResultsError: the folder may not be written, or another command writes there now.
    """
    if held(path):
        hold(path)
    else:
        path = check_output_folder(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        taken = False
        try:
            with held_signals(), locked(path.parent):
                if path.is_dir() and written_elsewhere(path):
                    raise ResultsError(f"{path}: {IN_USE}")
                if kind is not None and path.is_dir() and results_kind(path) not in (None, kind):
                    if foreign_files(path):  # put there since the check above: left as they are
                        raise ResultsError(f"{path}: now also holds files the tool did not write; nothing was written")
                    staging = Path(tempfile.mkdtemp(prefix=f".{path.name}.staging-", dir=path.parent))
                    apply_umask(staging, folder=True)
                    (staging / MARKER).touch()
                    _swap_in(staging, path)
                path.mkdir(exist_ok=True)
                (path / MARKER).touch()
                hold(path)
                taken = True
        except BaseException:  # e.g. Ctrl-C, held back until the block's end: the lock goes too
            if taken:
                release(path)
            raise
        shutil.rmtree(path / PREVIOUS / PREVIOUS, ignore_errors=True)
    try:
        yield path
    finally:
        release(path)


_AT_FDCWD = -100
_RENAME_EXCHANGE = 2


def _exchange(a: Path, b: Path) -> bool:
    """Swap two existing paths in one atomic step (Linux renameat2); False where the system
    cannot."""
    try:
        renameat2 = ctypes.CDLL(None, use_errno=True).renameat2
    except (AttributeError, OSError):
        return False
    done = renameat2(_AT_FDCWD, os.fsencode(a), _AT_FDCWD, os.fsencode(b), _RENAME_EXCHANGE)
    return bool(done == 0)


def _unsaved_name(out_dir: Path) -> Path:
    return Path(tempfile.mkdtemp(prefix=f"{out_dir.name}.unsaved-", dir=out_dir.parent))


def commit_folder(out_dir: Path, fill: Callable[[Path], None]) -> Path:
    """Let ``fill`` write a folder's files into a staging folder beside ``out_dir``, then
    move it into place in one step; returns ``out_dir``.

    Under a lock on the parent folder and with SIGINT/SIGTERM held: the staging folder is
    renamed onto ``out_dir``, or, where a results folder is there already, swapped with it
    in one atomic step (Linux; elsewhere two renames, with everything inside the staging
    folder in between) and the old folder moved in as ``previous/`` (its own ``previous/``
    dropped). An interruption
    while ``fill`` runs removes the staging folder. Should ``out_dir`` have become something
    other than a results folder meanwhile, the new results are kept beside it under a name
    of their own, reported in the error.

    Raises:
        ResultsError: ``out_dir`` may not be written (see :func:`check_output_folder`).
    """
    out_dir = check_output_folder(Path(out_dir))
    out_dir.parent.mkdir(parents=True, exist_ok=True)
    staging = Path(tempfile.mkdtemp(prefix=f".{out_dir.name}.staging-", dir=out_dir.parent))
    try:
        apply_umask(staging, folder=True)
        fill(staging)
        (staging / MARKER).touch()
    except BaseException:
        shutil.rmtree(staging, ignore_errors=True)
        raise
    with held_signals(), locked(out_dir.parent):
        replaced = out_dir.is_dir() and not out_dir.is_symlink()
        elsewhere = replaced and written_elsewhere(out_dir)
        foreign = replaced and (not is_results_folder(out_dir) or bool(foreign_files(out_dir)))
        if elsewhere or (foreign and any(out_dir.iterdir())):
            kept = _unsaved_name(out_dir)
            os.replace(staging, kept)
            why = "a sweep or benchmark began writing there" if elsewhere else "became a folder of other files"
            raise ResultsError(f"{out_dir}: {why} during the run; results kept in {kept}")
        _swap_in(staging, out_dir)
    shutil.rmtree(out_dir / PREVIOUS / PREVIOUS, ignore_errors=True)
    return out_dir


def _swap_in(staging: Path, out_dir: Path) -> None:
    """Move ``staging`` into place as ``out_dir``: renamed onto it, or, where a folder is there
    already, swapped with it in one atomic step (Linux; elsewhere two renames, with everything
    inside ``staging`` in between) and the old folder moved in as ``previous/``. The caller
    holds the parent folder's lock."""
    if not (out_dir.is_dir() and not out_dir.is_symlink()):
        os.rename(staging, out_dir)
    elif _exchange(staging, out_dir):  # one step: the new folder in place, the old at `staging`
        if any(staging.iterdir()):
            os.rename(staging, out_dir / PREVIOUS)
        else:
            staging.rmdir()
    else:  # two steps; in between, everything is inside `staging`
        if any(out_dir.iterdir()):
            os.rename(out_dir, staging / PREVIOUS)
        else:
            out_dir.rmdir()
        os.rename(staging, out_dir)


FORMATS = {"mp4": ".mp4", "gif": ".gif", "png": ".png"}


def check_render_out(out: Path | None, results: Path, kind: str) -> Path:
    """The file a replay (``mp4``, ``gif``) or frame (``png``) is written to: ``out``, or
    RESULTS/replay.mp4, replay.gif, frame.png; checked before any rendering.

    Raises:
        ResultsError: ``out`` names a folder or has another extension than the format's.
    """
    suffix = FORMATS[kind]
    if out is None:
        return Path(results) / (f"frame{suffix}" if kind == "png" else f"replay{suffix}")
    out = Path(out)
    check_new_names(Path(os.path.abspath(out)), "file")
    if out.is_dir():
        raise ResultsError(f"{out}: is a folder; --out expects a file name ending in {suffix}")
    if out.suffix.lower() != suffix:
        raise ResultsError(
            f"{out}: --out must end in {suffix} for a {kind.upper()}, got {out.suffix or 'no extension'!r}"
        )
    # The file's folder (created if missing) must be one the file can be written in, tried
    # now: after the rendering, a read-only mount or a file in the way would cost the frames.
    parent = Path(os.path.abspath(out)).parent
    busy = written_at_or_above(parent)  # a sweep's or benchmark's folder, being written
    if busy is not None:
        raise ResultsError(f"{out}: {busy} is {IN_USE}")
    for ancestor in (parent, *parent.parents):
        if ancestor.exists():
            if not ancestor.is_dir():
                raise ResultsError(f"{out}: {ancestor} is a file, not a folder")
            problem = write_problem(ancestor)
            if problem is not None:
                raise ResultsError(f"{out}: cannot write in {ancestor} ({problem})")
            break
    return out
