"""The infrastructure seam: application factories, their registry, and the launch.

An infrastructure application is a factory::

    InfrastructureAppFactory = Callable[[Context, InfrastructureSpec, dict], None]

called once per infrastructure node that lists it: it adds the application's node(s) to
the context, in the node's namespace ``/<spec.id>/``, given the node (``spec.id``,
``spec.downtrack_m``, ``spec.offset_m``) and the application's parameters (the scenario
entry without its ``app`` key; already checked against the factory's ``Params`` when
the factory declares one).  A factory may carry a ``Params`` dataclass attribute: the
parameters are then validated with :func:`carma.core.params.validate_params` when the
scenario loads, so a bad key fails there with the file, the key and the reason.

Applications are found by name like drivers and plug-ins (:class:`carma.core.registry.Registry`:
the built-in table first, then the ``carma.infrastructure_apps`` entry points; the first
registration of a name wins; imported on first use).  A third-party package registers one
with::

    [project.entry-points."carma.infrastructure_apps"]
    my_app = "my_package.rsu:add_my_app"

An unknown name or a target that fails to import is one line at scenario load naming the
infrastructure id and the application (:class:`InfrastructureAppError`).

:func:`launch_infrastructure` starts one infrastructure node: its radios (a DSRC broadcast
radio and a cellular point-to-point link, the simulated comms drivers bound to the node's
radio id, so frames go through the world's channel model, ``sim/radio.py``) in
``/<id>/drivers``, then every application of the node.  An application sends
``carma_msgs/V2xFrame`` on ``/<id>/drivers/comms/outbound`` (:data:`COMMS_OUTBOUND`;
``channel "dsrc"`` broadcasts, ``channel "cellular"`` with ``peer_id`` goes to that node)
and hears what the radios receive on ``/<id>/drivers/comms/inbound`` (:data:`COMMS_INBOUND`,
``peer_id`` = the sender), exactly as a vehicle's Message node does.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Iterable, Mapping, Sequence
from typing import Any, Protocol

from carma.core.errors import ConfigError
from carma.core.params import validate_params
from carma.core.registry import Registry, load_failure
from carma.drivers.health import StreamSpec
from carma.drivers.sim.comms import SimCellularDriver, SimDsrcDriver

__all__ = [
    "BUILTIN_APPS",
    "COMMS_INBOUND",
    "COMMS_OUTBOUND",
    "ENTRY_POINT_GROUP",
    "InfrastructureAppError",
    "InfrastructureAppFactory",
    "InfrastructureAppRegistry",
    "InfrastructureCellularDriver",
    "InfrastructureDsrcDriver",
    "InfrastructureNode",
    "app_entries",
    "check_infrastructure_apps",
    "comms_topics",
    "launch_infrastructure",
    "load_app",
]

#: Entry-point group third-party infrastructure applications register under.
ENTRY_POINT_GROUP = "carma.infrastructure_apps"
#: What the registry calls its entries in messages.
KIND = "infrastructure app"
#: Applications shipped with carma.
BUILTIN_APPS: Mapping[str, str] = {
    "signal_controller": "carma.infrastructure.signal_controller:add_signal_controller",
    "speed_harmonization": "carma.infrastructure.speed_harmonization.app:speed_harmonization_app",
    "ramp_meter": "carma.infrastructure.ramp_meter:add_ramp_meter",
}

#: The node's radio topics, relative to ``/<infra id>``.
COMMS_OUTBOUND = "drivers/comms/outbound"
COMMS_INBOUND = "drivers/comms/inbound"


class InfrastructureNode(Protocol):
    """What a factory reads of the scenario's infrastructure entry
    (:class:`carma.sim.scenario.InfrastructureSpec`)."""

    id: str
    downtrack_m: float
    offset_m: float


InfrastructureAppFactory = Callable[[Any, Any, dict], None]
"""``factory(ctx, spec, params)``: add the app's node(s) for infrastructure node ``spec``."""


class InfrastructureAppError(ConfigError):
    """An infrastructure application is unknown, fails to load or has bad parameters."""


def comms_topics(infra_id: str) -> tuple[str, str]:
    """``(outbound, inbound)`` absolute V2xFrame topics of infrastructure node ``infra_id``."""
    return f"/{infra_id}/{COMMS_OUTBOUND}", f"/{infra_id}/{COMMS_INBOUND}"


def _load_error(name: str, target: str, reason: str) -> InfrastructureAppError:
    return InfrastructureAppError(load_failure(KIND, name, target, reason))


class InfrastructureAppRegistry(Registry):
    """Name -> ``"module:factory"``: :data:`BUILTIN_APPS`, then the entry points."""

    def __init__(self, builtins: Mapping[str, str] = BUILTIN_APPS,
                 entry_points: Iterable[Any] | None = None) -> None:
        super().__init__(KIND, builtins, ENTRY_POINT_GROUP, base=None, unknown_error=InfrastructureAppError,
                         load_error=_load_error, entry_points=entry_points)

    def load(self, name: str) -> Any:
        factory = super().load(name)
        if not callable(factory):
            self._loaded.pop(name, None)
            raise _load_error(name, self.target(name), "not callable")
        return factory


_registry: InfrastructureAppRegistry | None = None


def _default_registry() -> InfrastructureAppRegistry:
    global _registry
    if _registry is None:
        _registry = InfrastructureAppRegistry()
    return _registry


def load_app(name: str, infra_id: str = "", registry: InfrastructureAppRegistry | None = None
             ) -> InfrastructureAppFactory:
    """The factory registered as ``name``; the error names ``infra_id`` when given."""
    try:
        return (registry or _default_registry()).load(name)
    except InfrastructureAppError as exc:
        if not infra_id:
            raise
        raise InfrastructureAppError(f"infrastructure {infra_id!r}: {exc}") from exc.__cause__


def app_entries(apps: Sequence[Mapping[str, Any]], infra_id: str, source: str = "<scenario>",
                where: str = "", registry: InfrastructureAppRegistry | None = None) -> list[tuple[str, dict[str, Any]]]:
    """``(name, params)`` of every entry of an infrastructure node's ``apps`` list.

    Each entry is ``{app: NAME, ...params}``; the name must be registered and the
    params must validate against the factory's ``Params`` (when it declares one).
    """
    out: list[tuple[str, dict[str, Any]]] = []
    for k, entry in enumerate(apps):
        at = f"{where}.apps[{k}]" if where else f"apps[{k}]"
        if not isinstance(entry, Mapping):
            raise InfrastructureAppError(f"{source}: key '{at}': expected a mapping with an 'app' key")
        name = entry.get("app")
        if not isinstance(name, str) or not name:
            raise InfrastructureAppError(f"{source}: key '{at}.app': infrastructure {infra_id!r} needs an "
                                         "app name")
        try:
            factory = load_app(name, infra_id, registry)
        except InfrastructureAppError as exc:
            raise InfrastructureAppError(f"{source}: key '{at}.app': {exc}") from exc.__cause__
        params = {key: value for key, value in entry.items() if key != "app"}
        schema = getattr(factory, "Params", None)
        if schema is not None and dataclasses.is_dataclass(schema):
            try:
                validate_params(schema, params, source, prefix=at)
            except ConfigError as exc:
                raise InfrastructureAppError(str(exc)) from exc
        out.append((name, params))
    return out


def check_infrastructure_apps(nodes: Sequence[Any], source: str = "<scenario>") -> None:
    """Check every app of every infrastructure node (``nodes`` have ``id`` and ``apps``)."""
    for k, node in enumerate(nodes):
        app_entries(getattr(node, "apps", ()) or (), node.id, source, f"infrastructure[{k}]")


class InfrastructureDsrcDriver(SimDsrcDriver):
    """The roadside unit's DSRC radio: the simulated DSRC driver bound to the node's radio id.

    A roadside unit is powered by its cabinet, not by a vehicle's bus: the world publishes
    no vehicle truth for it, so the radio declares no device-bus heartbeat stream."""

    def declared_streams(self) -> tuple[StreamSpec, ...]:
        return ()


class InfrastructureCellularDriver(SimCellularDriver):
    """The infrastructure node's cellular (backhaul) link; see :class:`InfrastructureDsrcDriver`."""

    def declared_streams(self) -> tuple[StreamSpec, ...]:
        return ()


def launch_infrastructure(ctx: Any, spec: Any, registry: InfrastructureAppRegistry | None = None,
                          source: str = "<scenario>") -> dict[str, Any]:
    """Start infrastructure node ``spec``: its radios in ``/<id>/drivers``, then its apps.

    Returns the radio driver nodes by name (``dsrc``, ``cellular``).  The node's
    applications (``spec.apps``) are loaded and their params checked again, so a
    caller that skipped :func:`check_infrastructure_apps` still gets the one-line error.
    """
    namespace = f"/{spec.id}/drivers"
    radios = {
        "dsrc": ctx.add_node(InfrastructureDsrcDriver, "dsrc", namespace, {"vehicle_id": spec.id},
                             params_source=f"infrastructure {spec.id!r} dsrc radio"),
        "cellular": ctx.add_node(InfrastructureCellularDriver, "cellular", namespace, {"vehicle_id": spec.id},
                                 params_source=f"infrastructure {spec.id!r} cellular link"),
    }
    for name, params in app_entries(getattr(spec, "apps", ()) or (), spec.id, source, registry=registry):
        factory = load_app(name, spec.id, registry)
        factory(ctx, spec, dict(params))
    return radios
