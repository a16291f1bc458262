"""Drivers by name: a built-in table merged with the ``carma.drivers`` entry point group.

The policy is carma's one registry policy (:mod:`carma.core.registry`, shared with the
guidance plug-ins): each name maps to a ``"module:Class"`` target that is imported only
when the driver is asked for, so a missing vendor library breaks only the driver that
needs it; the first registration of a name wins (built-ins first, then entry points in
order), a later claim with another target is ignored with a warning and listed in
:attr:`DriverRegistry.conflicts`, one repeating the same target is harmless.  A
third-party package adds drivers with::

    [project.entry-points."carma.drivers"]
    acme_radar = "acme_carma.radar:AcmeRadarDriver"
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from typing import Any

from carma.core.registry import Registry
from carma.drivers.errors import DriverLoadError, UnknownDriverError

__all__ = [
    "ENTRY_POINT_GROUP",
    "BUILTIN_DRIVERS",
    "DriverRegistry",
    "default_registry",
    "load_driver",
    "available_drivers",
]

#: Entry-point group third-party drivers register under.
ENTRY_POINT_GROUP = "carma.drivers"

#: Drivers shipped with carma: the simulated ones (``carma.drivers.sim``) and the hardware
#: ones (``carma.drivers.hardware``: python-can + cantools, NMEA 0183, an OBU over UDP).
BUILTIN_DRIVERS: dict[str, str] = {
    "sim_gnss": "carma.drivers.sim.gnss:SimGnssDriver",
    "sim_can": "carma.drivers.sim.can:SimCanDriver",
    "sim_controller": "carma.drivers.sim.controller:SimControllerDriver",
    "sim_steering": "carma.drivers.sim.steering:FakeSteeringDriver",
    "sim_radar": "carma.drivers.sim.radar:SimRadarDriver",
    "sim_dsrc": "carma.drivers.sim.comms:SimDsrcDriver",
    "sim_cellular": "carma.drivers.sim.comms:SimCellularDriver",
    "hw_can": "carma.drivers.hardware.can_bus:HardwareCanDriver",
    "hw_j1939": "carma.drivers.hardware.j1939:J1939CanDriver",
    "hw_gnss_nmea": "carma.drivers.hardware.gnss_nmea:NmeaGnssDriver",
    "hw_dsrc_obu": "carma.drivers.hardware.dsrc_obu:DsrcObuDriver",
    "hw_radar_can": "carma.drivers.hardware.radar_can:CanRadarDriver",
    "hw_controller_can": "carma.drivers.hardware.controller_can:CanControllerDriver",
    "hw_lights_can": "carma.drivers.hardware.controller_can:CanLightsDriver",
}


def _driver_base() -> type:
    # imported on first load: carma.drivers.base pulls in the node runtime and messages
    from carma.drivers.base import Driver

    return Driver


class DriverRegistry(Registry):
    """The driver table; classes are imported on demand and cached.

    ``entry_points`` defaults to the installed ``carma.drivers`` group; tests pass their own
    (objects with ``name`` and ``value``, like ``importlib.metadata.EntryPoint``).
    :meth:`load` raises :class:`UnknownDriverError` for an unknown name and
    :class:`DriverLoadError` (naming the driver, its target and the cause) when the import
    fails or the target is not a :class:`~carma.drivers.base.Driver` subclass.
    """

    def __init__(self, builtins: Mapping[str, str] = BUILTIN_DRIVERS,
                 entry_points: Iterable[Any] | None = None) -> None:
        super().__init__("driver", builtins, ENTRY_POINT_GROUP, base=_driver_base,
                         unknown_error=UnknownDriverError, load_error=DriverLoadError,
                         entry_points=entry_points)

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
