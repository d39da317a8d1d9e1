"""One exception hierarchy for the whole package.

``QpRedundancyError`` is the base. ``InputError`` and its subclasses mean that something a
user supplied (a configuration file, a scene, a results folder, a keyword argument) is wrong:
the command line maps them to exit status 2. Every other ``QpRedundancyError`` is a problem
of the environment (no OpenGL backend, no display) and maps to exit status 1. A failed QP
solve is never an exception: backends return it as a value and controllers handle it.
"""

from __future__ import annotations


class QpRedundancyError(Exception):
    """Base class of every error this package raises on purpose."""


# An error line quotes at most this many characters of any one value it embeds.
MAX_MESSAGE_CHARS = 400


def one_line(text: object, limit: int = MAX_MESSAGE_CHARS) -> str:
    """``text`` on one line (whitespace runs as one space), cut to ``limit`` characters."""
    line = " ".join(str(text).split())
    return line if len(line) <= limit else line[: limit - 5] + " ..."


class InputError(QpRedundancyError, ValueError):
    """Bad input supplied by the user; the message is one line of bounded length, however
    large the value it quotes."""

    def __init__(self, message: object = ""):
        super().__init__(one_line(message))


class ConfigError(InputError):
    """A configuration value is wrong.

    The message is one line naming the source (file, or ``<arguments>`` for Python keyword
    arguments), the dotted key and what was expected.

    Args:
        source: the file (or pseudo-file) the value came from.
        key: the dotted key of the value, empty for the whole document.
        expected: what was expected instead, in words.
    """

    def __init__(self, source: str, key: str, expected: str):
        # One line, whatever the cause said, and bounded: a 10 MB value is quoted in part.
        source, key = one_line(source, 200), one_line(key, 200)
        expected = one_line(expected, MAX_MESSAGE_CHARS)
        self.source, self.key, self.expected = source, key, expected
        super().__init__(f"{source}: {key or '<top level>'}: {expected}")

    def __reduce__(self) -> tuple[type[ConfigError], tuple[str, str, str]]:
        # Rebuilt from its parts when it crosses to another process (a sweep's workers).
        return (type(self), (self.source, self.key, self.expected))


class SceneError(InputError):
    """A scene file is missing, malformed, or lacks what the library needs."""


class ResultsError(InputError):
    """A folder holds no results (or damaged ones) for the command asked of it."""


class EnvironmentProblem(QpRedundancyError):
    """The machine cannot do what was asked (no OpenGL backend, no display)."""


class RenderError(EnvironmentProblem):
    """Rendering is not possible here."""


__all__ = [
    "ConfigError",
    "EnvironmentProblem",
    "InputError",
    "QpRedundancyError",
    "RenderError",
    "ResultsError",
    "SceneError",
]
