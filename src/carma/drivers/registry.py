"""Drivers by name: a built-in table merged with the ``carma.drivers`` entry point group.

As python-can does for its interfaces, each name maps to a ``"module:Class"`` target
that is imported only when the driver is asked for, so a missing vendor library breaks
only the driver that needs it.  A third-party package adds drivers with::

    [project.entry-points."carma.drivers"]
    acme_radar = "acme_carma.radar:AcmeRadarDriver"

Built-in names win over entry points that claim the same name for another target (the
conflict is listed in :attr:`DriverRegistry.conflicts`); an entry point that repeats a
built-in with the same target is harmless.
"""

from __future__ import annotations

import importlib.metadata
from collections.abc import Iterable, Mapping
from typing import Any

from carma.core.targets import TargetError, import_target
from carma.drivers.errors import DriverLoadError, UnknownDriverError

__all__ = [
    "ENTRY_POINT_GROUP",
    "BUILTIN_DRIVERS",
    "DriverRegistry",
    "default_registry",
    "load_driver",
    "available_drivers",
]

ENTRY_POINT_GROUP = "carma.drivers"

BUILTIN_DRIVERS: dict[str, str] = {
    "sim_gnss": "carma.drivers.sim.gnss:SimGnssDriver",
    "sim_can": "carma.drivers.sim.can:SimCanDriver",
    "sim_controller": "carma.drivers.sim.controller:SimControllerDriver",
    "sim_steering": "carma.drivers.sim.steering:FakeSteeringDriver",
    "sim_radar": "carma.drivers.sim.radar:SimRadarDriver",
    "sim_dsrc": "carma.drivers.sim.comms:SimDsrcDriver",
    "sim_cellular": "carma.drivers.sim.comms:SimCellularDriver",
}


def _entry_points() -> list[Any]:
    return list(importlib.metadata.entry_points(group=ENTRY_POINT_GROUP))


class DriverRegistry:
    """A name -> ``"module:Class"`` table; classes are imported on demand and cached.

    ``entry_points`` defaults to the installed ``carma.drivers`` group; tests pass their own
    (objects with ``name`` and ``value``, like ``importlib.metadata.EntryPoint``).
    """

    def __init__(self, builtins: Mapping[str, str] = BUILTIN_DRIVERS,
                 entry_points: Iterable[Any] | None = None) -> None:
        self._table: dict[str, str] = dict(builtins)
        self.conflicts: list[str] = []
        for ep in (_entry_points() if entry_points is None else entry_points):
            name, target = str(ep.name), str(ep.value)
            existing = self._table.get(name)
            if existing is not None and existing != target:
                self.conflicts.append(
                    f"entry point {name!r} = {target!r} ignored: name already maps to {existing!r}")
                continue
            self._table[name] = target
        self._loaded: dict[str, type] = {}

    def table(self) -> dict[str, str]:
        """Every known name and its ``"module:Class"`` target (nothing is imported)."""
        return dict(sorted(self._table.items()))

    def target(self, name: str) -> str:
        try:
            return self._table[name]
        except KeyError:
            known = ", ".join(sorted(self._table)) or "none"
            raise UnknownDriverError(f"unknown driver {name!r} (known drivers: {known})") from None

    def load(self, name: str) -> type:
        """Import and return the driver class registered as ``name``.

        Raises :class:`UnknownDriverError` for an unknown name and :class:`DriverLoadError`
        (naming the driver, its target and the cause) when the import fails or the target
        is not a :class:`~carma.drivers.base.Driver` subclass.
        """
        cached = self._loaded.get(name)
        if cached is not None:
            return cached
        target = self.target(name)
        from carma.drivers.base import Driver

        try:
            obj = import_target(target, Driver)
        except TargetError as exc:
            raise DriverLoadError(name, target, str(exc)) from exc.__cause__
        self._loaded[name] = obj
        return obj

    def available(self) -> dict[str, str | DriverLoadError]:
        """Every driver: its target if it imports, else the :class:`DriverLoadError`.

        This imports every registered driver; use :meth:`table` to list names only."""
        result: dict[str, str | DriverLoadError] = {}
        for name, target in self.table().items():
            try:
                self.load(name)
            except DriverLoadError as exc:
                result[name] = exc
            else:
                result[name] = target
        return result


_default: DriverRegistry | None = None


def default_registry() -> DriverRegistry:
    """The process-wide registry (built-ins plus installed entry points), made on first use."""
    global _default
    if _default is None:
        _default = DriverRegistry()
    return _default


def load_driver(name: str) -> type:
    """The driver class registered as ``name`` (see :meth:`DriverRegistry.load`)."""
    return default_registry().load(name)


def available_drivers() -> dict[str, str | DriverLoadError]:
    """Name -> ``"module:Class"`` for drivers that import, or the load error for those that do not."""
    return default_registry().available()
