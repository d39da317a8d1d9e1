"""Registries: a type's name in a configuration file -> the class that implements it.

Each kind of pluggable part (task types, controller types, QP backends) has one registry; a
class registers itself once, where it is defined, with the registry's decorator. Code outside
the package registers its own types the same way.
"""

from __future__ import annotations

import difflib
import inspect
import os
import re
from collections.abc import Callable, Iterator, Mapping
from typing import Generic, TypeVar

from ..errors import ConfigError, InputError

T = TypeVar("T")
# A type name as a configuration writes it after ``type:``.
_NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")


def _origin(entry: object) -> tuple[str, str] | None:
    """Where a class is defined: its qualified name and its file (None if it has none)."""
    if not isinstance(entry, type):
        return None
    try:
        path = inspect.getfile(entry)
    except (TypeError, OSError):
        return None
    return entry.__qualname__, os.path.realpath(path)


class Registry(Mapping[str, T], Generic[T]):
    """Named entries of one kind; ``register`` is a decorator.

    Args:
        kind: what the entries are, in words ("task type"), for error messages.
        name_of: how to read an entry's registered name.
    """

    def __init__(self, kind: str, name_of: Callable[[T], str], problem: Callable[[T], str | None] | None = None):
        self.kind = kind
        self._name_of = name_of
        self._problem = problem
        self._entries: dict[str, T] = {}

    def register(self, entry: T) -> T:
        """Add ``entry`` under its name.

        Raises:
            InputError: ``entry`` is not of this registry's kind (``problem`` says why), its
                name is not an identifier a configuration can write, or another entry has it.
        """
        label = entry.__name__ if isinstance(entry, type) else repr(entry)
        problem = self._problem(entry) if self._problem is not None else None
        if problem is not None:
            raise InputError(f"cannot register {label} as a {self.kind}: {problem}")
        try:
            name: object = self._name_of(entry)
        except AttributeError:  # no type_name at all
            name = None
        if not (isinstance(name, str) and _NAME.fullmatch(name)):
            raise InputError(f"cannot register {label}: expected a type_name of letters, digits and _, got {name!r}")
        taken = self._entries.get(name)
        # The same class of the same file, imported again (``import plugin`` in a script whose
        # experiment also names plugin.py): the later definition replaces the earlier.
        if taken is not None and taken is not entry:
            origin = _origin(taken)
            if origin is None or origin != _origin(entry):
                raise InputError(f"{self.kind} '{name}' is already registered")
        self._entries[name] = entry
        return entry

    def lookup(self, name: object, source: str, key: str) -> T:
        """The entry named ``name``, or a ConfigError at ``key`` listing the known ones."""
        if isinstance(name, str) and name in self._entries:
            return self._entries[name]
        close = difflib.get_close_matches(name, list(self._entries), n=1) if isinstance(name, str) else []
        hint = f"; did you mean '{close[0]}'?" if close else ""
        raise ConfigError(source, key, f"expected one of {', '.join(self._entries)}, got {name!r}{hint}")

    def __getitem__(self, name: str) -> T:
        return self._entries[name]

    def __iter__(self) -> Iterator[str]:
        return iter(self._entries)

    def __len__(self) -> int:
        return len(self._entries)
