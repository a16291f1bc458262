"""One registry policy for everything carma finds by name: drivers and guidance plug-ins.

As python-can does for its interfaces, a name maps to a ``"package.module:Class"`` target
that is imported only when that name is loaded, so a broken or missing vendor package
breaks only the entry that needs it.  A :class:`Registry` is built from

1. the built-in table (shipped with carma), then
2. the installed entry points of one group, in the order ``importlib.metadata`` lists them.

The policy, the same for every kind:

* **First registered wins.**  A name keeps the first target it was given: a built-in
  cannot be replaced by installing a package, and of two packages that claim one name
  the first listed keeps it.  A later claim with a *different* target is ignored with a
  warning (logged once per process, and kept in :attr:`Registry.conflicts`); one that
  repeats the same target (e.g. a package found twice on the path) is harmless.
* **Lazy, cached import.**  :meth:`Registry.table` imports nothing; :meth:`Registry.load`
  imports one target, checks it is a subclass of the registry's base class and caches it.
* **One wording for failures.**  An unknown name raises the kind's *unknown* error,
  ``unknown <kind> 'x' (known <kind>s: a, b)``; a target that fails to import, lacks the
  attribute or is not a subclass of the base raises the kind's *load* error,
  ``<kind> 'x' (module:Class) failed to load: <cause>``.

Each layer keeps its own error types (``drivers.errors``, ``guidance.errors``): it passes
them to the registry, which builds every message, so the user reads the same line
whatever failed to load.
"""

from __future__ import annotations

import logging
from collections.abc import Callable, Iterable, Mapping
from importlib import metadata
from typing import Any

from carma.core.targets import TargetError, import_target

__all__ = ["Registry", "entry_points_of", "load_failure", "unknown_name"]

_log = logging.getLogger(__name__)

#: Conflicts already warned about in this process (a registry may be built many times).
_warned: set[str] = set()


def entry_points_of(group: str) -> list[Any]:
    """The installed entry points of ``group`` (objects with ``name`` and ``value``)."""
    return list(metadata.entry_points(group=group))


def unknown_name(kind: str, name: str, known: Iterable[str]) -> str:
    """The one-line message for a name nothing registers."""
    names = ", ".join(sorted(known)) or "none"
    return f"unknown {kind} {name!r} (known {kind}s: {names})"


def load_failure(kind: str, name: str, target: str, reason: str) -> str:
    """The one-line message for a registered target that cannot be used."""
    return f"{kind} {name!r} ({target}) failed to load: {reason}"


class Registry:
    """A name -> ``"module:Class"`` table of one kind, with the policy of this module.

    Args:
        kind: what the entries are, as the user reads it ("driver", "guidance plug-in").
        builtins: the shipped table; registered first, so it wins every clash.
        group: the entry-point group third-party packages register under.
        base: the class every target must subclass, or a no-argument callable returning it
            (for a base whose module would import this one: it is resolved on first load).
        unknown_error: builds the exception for an unknown name from its message.
        load_error: builds the exception for a broken target from (name, target, reason).
        entry_points: the entry points to merge (objects with ``name`` and ``value``, like
            ``importlib.metadata.EntryPoint``); None reads the installed ``group``.
    """

    def __init__(self, kind: str, builtins: Mapping[str, str], group: str, *,
                 base: type | Callable[[], type] | None = None,
                 unknown_error: Callable[[str], Exception],
                 load_error: Callable[[str, str, str], Exception],
                 entry_points: Iterable[Any] | None = None) -> None:
        self.kind = kind
        self.group = group
        self._base = base
        self._unknown_error = unknown_error
        self._load_error = load_error
        self._table: dict[str, str] = {}
        #: One line per ignored claim on a name that was already registered.
        self.conflicts: list[str] = []
        for name, target in builtins.items():
            self._register(str(name), str(target), "built-in")
        for ep in entry_points_of(group) if entry_points is None else entry_points:
            self._register(str(ep.name), str(ep.value), f"entry point in {group!r}")
        self._loaded: dict[str, type] = {}

    def _register(self, name: str, target: str, source: str) -> None:
        existing = self._table.get(name)
        if existing is None:
            self._table[name] = target
            return
        if existing == target:
            return  # the same claim twice (a package found twice on the path): harmless
        line = f"{self.kind} {name!r}: {source} {target!r} ignored, the name already maps to {existing!r}"
        self.conflicts.append(line)
        if line not in _warned:
            _warned.add(line)
            _log.warning("%s", line)

    def table(self) -> dict[str, str]:
        """Every known name and its ``"module:Class"`` target, sorted (nothing is imported)."""
        return dict(sorted(self._table.items()))

    def names(self) -> list[str]:
        """Every known name, in registration order (built-ins first)."""
        return list(self._table)

    def __contains__(self, name: object) -> bool:
        return name in self._table

    def target(self, name: str) -> str:
        """The target registered as ``name``; the kind's unknown error if none is."""
        try:
            return self._table[name]
        except KeyError:
            raise self._unknown_error(unknown_name(self.kind, name, self._table)) from None

    def load(self, name: str) -> type:
        """Import and return the class registered as ``name`` (cached).

        Raises the kind's unknown error for an unknown name, and its load error (naming
        the entry, its target and the cause) when the import fails, the attribute is
        missing or the object is not a subclass of the base.
        """
        cached = self._loaded.get(name)
        if cached is not None:
            return cached
        target = self.target(name)
        base = self._base
        if base is not None and not isinstance(base, type):
            base = base()
        try:
            obj = import_target(target, base)
        except TargetError as exc:
            raise self._load_error(name, target, str(exc)) from exc.__cause__
        self._loaded[name] = obj
        return obj
