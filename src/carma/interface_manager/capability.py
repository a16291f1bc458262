"""The capability model: what the vehicle can do now, from the drivers' health.

Health is declared, not improvised (openpilot's ``services.py`` / ``SubMaster`` pattern):
each system capability of ``carma_msgs/SystemCapability`` is one row of a table naming
the driver capability categories that provide it and whether a DEGRADED provider still
counts.  Driver health itself is derived from declared rates twice over: a driver reports
FAULT when one of its declared device streams is stale (:mod:`carma.drivers.health`), and
the interface manager counts a driver as lost when its own DriverStatus stops for
``silence_periods`` of its expected rate (:mod:`carma.interface_manager.health`).

A capability is available when at least one bound provider is usable: OPERATIONAL, or
DEGRADED where the row accepts that, and not silent.  Every missing or degraded
capability gets one reason line naming the driver and why::

    forward_sensing: /veh1/drivers/radar FAULT: POST passed; no data on 'surroundings' for 0.6 s
    forward_sensing: no forward sensor driver
    forward_sensing degraded: /veh1/drivers/radar DEGRADED: 'surroundings' at 4.0 Hz (expected 10 Hz)

A row may be *bridged*: position stays available while the position driver is out if
the host state that sensor fusion publishes is fresh and still valid (dead reckoning on
CAN speed and yaw rate), with the reason ``position bridged by dead reckoning: ...``.

Pure logic, time passed in; :class:`~carma.interface_manager.node.InterfaceManagerNode`
publishes the result on ``/<vehicle>/interface_manager/capabilities``.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from typing import Any

from carma.interface_manager.errors import InterfaceManagerConfigError
from carma.interface_manager.monitor import DEGRADED, OPERATIONAL, DriverRecord

__all__ = [
    "SYSTEM_CAPABILITIES",
    "SystemCapabilitySpec",
    "DEFAULT_SYSTEM_CAPABILITIES",
    "CapabilitySnapshot",
    "CapabilityModel",
    "parse_system_capabilities",
]

#: The fields of carma_msgs/SystemCapability, in message order.
SYSTEM_CAPABILITIES = ("position", "forward_sensing", "lon_control", "lat_control", "v2x", "cellular")


@dataclass(frozen=True, slots=True)
class SystemCapabilitySpec:
    """One row: ``name`` (a SystemCapability field) is provided by drivers announcing any of
    ``categories``; ``accept_degraded`` lets a DEGRADED provider count; ``missing`` is the
    reason shown when no driver offers it at all; ``bridged`` lets a valid host state keep
    it available while its providers are out (position only)."""

    name: str
    categories: tuple[str, ...]
    missing: str
    accept_degraded: bool = True
    bridged: bool = False

    def __post_init__(self) -> None:
        if self.name not in SYSTEM_CAPABILITIES:
            raise InterfaceManagerConfigError(
                f"system_capabilities: unknown capability {self.name!r}; known: {', '.join(SYSTEM_CAPABILITIES)}")
        if not self.categories or not all(isinstance(c, str) and c for c in self.categories):
            raise InterfaceManagerConfigError(
                f"system_capabilities.{self.name}.categories: need a non-empty list of driver capability names")


DEFAULT_SYSTEM_CAPABILITIES: dict[str, SystemCapabilitySpec] = {
    spec.name: spec
    for spec in (
        SystemCapabilitySpec("position", ("position",), "no position driver", bridged=True),
        SystemCapabilitySpec("forward_sensing", ("sensor",), "no forward sensor driver"),
        SystemCapabilitySpec("lon_control", ("lon_controller",), "no longitudinal controller driver"),
        SystemCapabilitySpec("lat_control", ("lat_controller",), "no lateral controller driver"),
        SystemCapabilitySpec("v2x", ("dsrc",), "no DSRC radio driver"),
        SystemCapabilitySpec("cellular", ("cellular",), "no cellular radio driver"),
    )
}

_FIELDS = ("categories", "accept_degraded", "missing")


def parse_system_capabilities(
    raw: Mapping[str, Mapping[str, Any]] | None,
    base: Mapping[str, SystemCapabilitySpec] = DEFAULT_SYSTEM_CAPABILITIES,
) -> dict[str, SystemCapabilitySpec]:
    """Merge ``raw`` (capability -> {categories, accept_degraded, missing}) over ``base``."""
    table = dict(base)
    if not raw:
        return table
    if not isinstance(raw, Mapping):
        raise InterfaceManagerConfigError(
            f"system_capabilities: expected a mapping of capability -> settings, got {type(raw).__name__}")
    for name, settings in raw.items():
        where = f"system_capabilities.{name}"
        if name not in table:
            raise InterfaceManagerConfigError(
                f"{where}: unknown capability; known: {', '.join(SYSTEM_CAPABILITIES)}")
        if not isinstance(settings, Mapping):
            raise InterfaceManagerConfigError(f"{where}: expected a mapping, got {type(settings).__name__}")
        unknown = sorted(set(settings) - set(_FIELDS))
        if unknown:
            raise InterfaceManagerConfigError(f"{where}: unknown key(s) {unknown}; allowed {list(_FIELDS)}")
        if "accept_degraded" in settings and not isinstance(settings["accept_degraded"], bool):
            raise InterfaceManagerConfigError(
                f"{where}.accept_degraded: expected true/false, got {settings['accept_degraded']!r}")
        categories = settings.get("categories", table[name].categories)
        if isinstance(categories, str) or not isinstance(categories, Iterable):
            raise InterfaceManagerConfigError(f"{where}.categories: expected a list of names, got {categories!r}")
        previous = table[name]
        table[name] = SystemCapabilitySpec(
            name, tuple(categories), str(settings.get("missing", previous.missing)),
            settings.get("accept_degraded", previous.accept_degraded), previous.bridged)
    return table


@dataclass(frozen=True, slots=True)
class CapabilitySnapshot:
    """What the vehicle can do at one instant: a bool per capability and the reasons."""

    available: Mapping[str, bool]
    reasons: tuple[str, ...]

    def __getitem__(self, name: str) -> bool:
        return self.available[name]

    def key(self) -> tuple[Any, ...]:
        """What makes two snapshots different (publish on change)."""
        return tuple(self.available[n] for n in SYSTEM_CAPABILITIES) + self.reasons

    def missing(self) -> list[str]:
        return [n for n in SYSTEM_CAPABILITIES if not self.available[n]]


class CapabilityModel:
    """Evaluates the table against the interface manager's driver records."""

    def __init__(self, table: Mapping[str, SystemCapabilitySpec] = DEFAULT_SYSTEM_CAPABILITIES) -> None:
        self._table = {name: table[name] for name in SYSTEM_CAPABILITIES}

    @property
    def table(self) -> dict[str, SystemCapabilitySpec]:
        return dict(self._table)

    def evaluate(self, drivers: Iterable[DriverRecord], bridge: tuple[bool, str] = (False, "")) -> CapabilitySnapshot:
        """The snapshot for ``drivers``; ``bridge`` is (host position still valid, why not)."""
        records = sorted(drivers, key=lambda r: r.name)
        available: dict[str, bool] = {}
        reasons: list[str] = []
        for name, spec in self._table.items():
            providers = [r for r in records if any(c in r.capabilities for c in spec.categories)]
            ok = [r for r in providers if not r.lost and r.status == OPERATIONAL]
            degraded = [r for r in providers if not r.lost and r.status == DEGRADED]
            if ok:
                available[name] = True
                continue
            if degraded and spec.accept_degraded:
                available[name] = True
                reasons.append(f"{name} degraded: " + "; ".join(r.describe() for r in degraded))
                continue
            why = "; ".join(r.describe() for r in providers) if providers else spec.missing
            if spec.bridged and providers and bridge[0]:
                available[name] = True
                reasons.append(f"{name} bridged by dead reckoning: {why}")
                continue
            available[name] = False
            if spec.bridged and providers and bridge[1]:
                why = f"{why}; {bridge[1]}"
            reasons.append(f"{name}: {why}")
        return CapabilitySnapshot(available, tuple(reasons))
