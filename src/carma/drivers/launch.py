"""Start drivers by registry name; a driver that cannot be loaded is reported, not fatal.

:func:`start_driver` loads the class from the registry and adds it to the context under
``/<vehicle>/drivers``.  When the import fails (a missing vendor library, a typo in an
entry point), an :class:`UnloadableDriver` takes its place: it publishes FAULT on the
discovery topic with the load error as its message (so the interface manager sees the
capability as failed, not merely absent), logs the error and raises one WARNING
SystemAlert.  The rest of the platform keeps running.  Bad *parameters* are different:
they raise :class:`~carma.core.errors.ConfigError`, because config is validated when
loaded.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from carma.drivers.base import Driver, DriverParams
from carma.drivers.errors import DeviceError, DriverLoadError, UnknownDriverError
from carma.drivers.registry import DriverRegistry, default_registry
from carma.msgs import carma_msgs, header

__all__ = ["DriverSpec", "UnloadableDriver", "UnloadableParams", "start_driver", "start_drivers"]


@dataclass(frozen=True)
class DriverSpec:
    """One driver to start: registry name, node name, parameters, and the capabilities it
    is expected to provide (reported by the stand-in if it cannot be loaded)."""

    driver: str
    name: str
    params: Mapping[str, Any] = field(default_factory=dict)
    capabilities: tuple[str, ...] = ()


@dataclass
class UnloadableParams(DriverParams):
    reason: str = ""
    declared_capabilities: list[str] = field(default_factory=list)
    alert_topic: str = ""


class UnloadableDriver(Driver):
    """Stands in for a driver whose class failed to load: always FAULT, with the reason."""

    Params = UnloadableParams

    def setup_device(self) -> None:
        self.capabilities = tuple(self.params.declared_capabilities)
        self._alert_pub = self.create_publisher(
            carma_msgs.SystemAlert, self.params.alert_topic or f"/{self.vehicle_id}/system_alert")

    def post_device(self) -> str:
        raise DeviceError(self.params.reason or "driver failed to load")

    def on_activate(self) -> None:
        super().on_activate()
        self.log.error(self.params.reason)
        self._alert_pub.publish(carma_msgs.SystemAlert(
            header=header(self.now()), type=carma_msgs.SystemAlert.WARNING, source=self.fqn,
            description=self.params.reason,
        ))


def start_driver(context: Any, vehicle_id: str, spec: DriverSpec,
                 registry: DriverRegistry | None = None, *, origins: Mapping[str, str] | None = None,
                 prefix: str = "") -> Driver:
    """Add the driver ``spec`` describes to ``context`` in ``/<vehicle_id>/drivers``.

    Returns the driver node, or an :class:`UnloadableDriver` if its class cannot be loaded.
    """
    registry = registry or default_registry()
    namespace = f"/{vehicle_id}/drivers"
    try:
        cls = registry.load(spec.driver)
    except (UnknownDriverError, DriverLoadError) as exc:
        return context.add_node(UnloadableDriver, spec.name, namespace, {
            "reason": str(exc), "declared_capabilities": list(spec.capabilities),
            "vehicle_id": vehicle_id,
        })
    params = dict(spec.params)
    params.setdefault("vehicle_id", vehicle_id)
    return context.add_node(cls, spec.name, namespace, params, params_source=f"driver {spec.name!r}",
                            params_origins=origins, params_prefix=prefix)


def start_drivers(context: Any, vehicle_id: str, specs: list[DriverSpec],
                  registry: DriverRegistry | None = None) -> list[Driver]:
    """:func:`start_driver` for each spec, in order."""
    return [start_driver(context, vehicle_id, spec, registry) for spec in specs]
