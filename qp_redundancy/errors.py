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


class InputError(QpRedundancyError, ValueError):
    """Bad input supplied by the user; the message is one line."""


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
        expected = " ".join(str(expected).split())  # one line, whatever the cause said
        self.source, self.key, self.expected = source, key, expected
        super().__init__(f"{source}: {key or '<top level>'}: {expected}")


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
