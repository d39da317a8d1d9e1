"""Whether and with what mode the tool may write a file or folder: a write tried for real,
and the permission bits a new file gets (the umask's, or those of the file it replaces)."""

from __future__ import annotations

import os
import stat
import tempfile
from pathlib import Path


def write_problem(folder: Path) -> str | None:
    """Why nothing can be written in ``folder``, tried for real (a read-only mount or an
    immutable folder passes a permission check); None when something can."""
    try:
        tempfile.TemporaryDirectory(dir=folder, prefix=".qp-redundancy-probe-").cleanup()
    except OSError as exc:
        return str(exc.strerror or exc)
    return None


def umask() -> int:
    """The process's file-creation mask (read without changing it for long)."""
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def apply_umask(path: Path, folder: bool) -> None:
    """Give ``path`` (made 0700/0600 by :mod:`tempfile`) the mode a plain mkdir or open would."""
    os.chmod(path, (0o777 if folder else 0o666) & ~umask())


def keep_mode(temporary: Path, target: Path) -> None:
    """Give ``temporary`` the permission bits of ``target`` if it exists, else the umask's."""
    try:
        mode = stat.S_IMODE(os.stat(target).st_mode)
    except FileNotFoundError:
        mode = 0o666 & ~umask()
    os.chmod(temporary, mode)
