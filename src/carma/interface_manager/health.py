"""The declared health table: each capability's criticality and expected status rate.

Health is declared, not improvised (openpilot's ``services.py`` pattern): the interface
manager derives alive / silent / usable for every driver from this table alone.  A
capability that a driver announces but the table does not list is treated as
non-critical with the default rate.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from carma.interface_manager.errors import InterfaceManagerConfigError

__all__ = [
    "CapabilitySpec",
    "DEFAULT_CAPABILITIES",
    "parse_capability_table",
    "spec_for",
]


@dataclass(frozen=True, slots=True)
class CapabilitySpec:
    """How the interface manager treats drivers offering one capability category.

    ``critical``: the system cannot run without a usable provider (a loss is FATAL and
    readiness requires one).  ``expected_status_rate_hz``: the DriverStatus rate; a driver
    is silent after ``silence_periods`` periods without a status.  ``accept_degraded``:
    a DEGRADED provider still counts as present (CARMA v2 accepted a degraded position
    driver).
    """

    name: str
    critical: bool = False
    expected_status_rate_hz: float = 1.0
    silence_periods: float = 3.0
    accept_degraded: bool = True

    def __post_init__(self) -> None:
        if not self.name:
            raise InterfaceManagerConfigError("capability table: capability name must not be empty")
        for key in ("expected_status_rate_hz", "silence_periods"):
            value = getattr(self, key)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0.0):
                raise InterfaceManagerConfigError(
                    f"capability table: {self.name}.{key} must be > 0, got {value!r}"
                )

    @property
    def silence_timeout_s(self) -> float:
        """Seconds without a DriverStatus after which a provider counts as lost."""
        return self.silence_periods / self.expected_status_rate_hz


DEFAULT_CAPABILITIES: dict[str, CapabilitySpec] = {
    spec.name: spec
    for spec in (
        CapabilitySpec("lon_controller", critical=True),
        CapabilitySpec("position", critical=True),
        CapabilitySpec("lat_controller"),
        CapabilitySpec("can"),
        CapabilitySpec("sensor"),
        CapabilitySpec("comms"),
        CapabilitySpec("dsrc"),
        CapabilitySpec("cellular"),
        CapabilitySpec("lightbar"),
    )
}

_FIELDS = ("critical", "expected_status_rate_hz", "silence_periods", "accept_degraded")


def parse_capability_table(
    raw: Mapping[str, Mapping[str, Any]] | None,
    base: Mapping[str, CapabilitySpec] = DEFAULT_CAPABILITIES,
) -> dict[str, CapabilitySpec]:
    """Merge ``raw`` (capability -> {field: value}) over ``base``; unknown fields are rejected."""
    table = dict(base)
    if raw is None:
        return table
    if not isinstance(raw, Mapping):
        raise InterfaceManagerConfigError(
            f"capabilities: expected a mapping of capability -> settings, got {type(raw).__name__}"
        )
    for name, settings in raw.items():
        if not isinstance(settings, Mapping):
            raise InterfaceManagerConfigError(
                f"capabilities.{name}: expected a mapping, got {type(settings).__name__}"
            )
        unknown = sorted(set(settings) - set(_FIELDS))
        if unknown:
            raise InterfaceManagerConfigError(
                f"capabilities.{name}: unknown key(s) {unknown}; allowed {list(_FIELDS)}"
            )
        for key in ("critical", "accept_degraded"):
            if key in settings and not isinstance(settings[key], bool):
                raise InterfaceManagerConfigError(
                    f"capabilities.{name}.{key}: expected true/false, got {settings[key]!r}"
                )
        previous = table.get(str(name), CapabilitySpec(str(name)))
        values = {key: settings.get(key, getattr(previous, key)) for key in _FIELDS}
        table[str(name)] = CapabilitySpec(str(name), **values)
    return table


def spec_for(table: Mapping[str, CapabilitySpec], capability: str) -> CapabilitySpec:
    """The table row for ``capability``, or a non-critical default row if it is not declared."""
    spec = table.get(capability)
    return spec if spec is not None else CapabilitySpec(capability)
