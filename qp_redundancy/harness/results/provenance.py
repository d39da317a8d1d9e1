"""Where a results folder came from: the command line, the commit of the code (and whether
the working tree had uncommitted changes) and the date, stored with the results and printed at
the top of report.md."""

from __future__ import annotations

import shlex
import subprocess
import sys
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

from ..._version import __version__

SOURCE = Path(__file__).resolve().parents[3]  # the checkout holding the package, if any


def _git(*args: str) -> str | None:
    if not (SOURCE / "pyproject.toml").is_file():  # an installed package, not a checkout
        return None
    try:
        done = subprocess.run(
            ["git", "-C", str(SOURCE), *args], capture_output=True, text=True, timeout=10, check=False
        )
    except (OSError, subprocess.SubprocessError):
        return None
    return done.stdout if done.returncode == 0 else None


def provenance(command: list[str] | None = None) -> dict[str, Any]:
    """The command line (default: this process's), the commit, whether the tree was dirty
    (tracked files changed; None outside a git checkout), the package version and the UTC date."""
    argv = command if command is not None else ["qp-redundancy", *sys.argv[1:]]
    commit = _git("rev-parse", "HEAD")
    status = _git("status", "--porcelain", "--untracked-files=no") if commit else None
    return {
        "command": shlex.join(argv),
        "commit": commit.strip() if commit else None,
        "dirty": bool(status.strip()) if status is not None else None,
        "version": __version__,
        "date": datetime.now(timezone.utc).strftime("%Y-%m-%d %H:%M:%S UTC"),
    }


def provenance_lines(record: dict[str, Any] | None) -> list[str]:
    """Markdown lines for report.md: command, commit (dirty or clean), version and date."""
    if not record:
        return ["- Command, commit and date: not recorded (results written by an older version)."]
    if record.get("commit"):
        state = "with uncommitted changes" if record.get("dirty") else "clean working tree"
        commit = f"`{record['commit']}` ({state})"
    else:
        commit = "unknown (not run from a git checkout)"
    return [
        f"- Command: `{record.get('command', '?')}`",
        f"- Commit: {commit}",
        f"- qp-redundancy {record.get('version', '?')}",
        f"- Run on {record.get('date', '?')}",
    ]
