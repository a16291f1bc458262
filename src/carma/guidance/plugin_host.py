"""The adapters that give each guidance plug-in its :class:`PluginServices` over the node.

A plug-in never sees the node: it gets a service locator whose UI, pub/sub, alerts and
logger are small adapters over the guidance node, and whose route, vehicle and roadway
are providers of what guidance knows now.  Topic names a plug-in uses resolve under
``/<veh>/guidance``; a plug-in's subscription callback that raises is logged, never
breaks the node.  The plug-in services of the node (``set_plugin_activation``,
``get_plugins``) are answered here too.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Protocol

from carma.core import names
from carma.guidance.errors import GuidanceError
from carma.guidance.plugins.manager import PluginManager
from carma.guidance.plugins.route import RouteView
from carma.guidance.plugins.services import (
    AlertLevel,
    InstructionAction,
    InstructionType,
    PluginServices,
    RoadwayObject,
    SpeedLimitCommand,
    VehicleState,
)
from carma.guidance.state_machine import GuidanceState
from carma.msgs import carma_msgs

__all__ = ["NodeLog", "HostNode", "PluginWorld", "node_world", "plugin_services", "activation_response", "plugins_response",
           "plugin_alert"]


class NodeLog(Protocol):
    """The node logger (``carma.core.node.NodeLogger``)."""

    def debug(self, msg: str) -> None: ...
    def info(self, msg: str) -> None: ...
    def warn(self, msg: str) -> None: ...
    def error(self, msg: str) -> None: ...


class HostNode(Protocol):
    """What the adapters use of the guidance node."""

    fqn: str
    log: NodeLog

    def now(self) -> float: ...
    def create_publisher(self, msg_type: type, topic: str) -> Any: ...
    def create_subscription(self, msg_type: type, topic: str, callback: Callable[[Any], None]) -> Any: ...
    def instruct(self, text: str, kind: InstructionType = InstructionType.INFO,
                 action: InstructionAction = InstructionAction.NONE, source: str = "") -> None: ...
    def raise_alert(self, alert_type: int, description: str) -> None: ...


@dataclass(frozen=True)
class PluginWorld:
    """What guidance shares with every plug-in: providers of its current knowledge and its
    components (``tactical_lookup`` finds another plug-in's tactical interface;
    ``replan(plugin, reason)`` is the cycle's replan request; ``speed_limit`` the operator's
    speed limit in force)."""

    params: Mapping[str, Mapping[str, Any]]
    route: Callable[[], RouteView | None]
    vehicle: Callable[[], VehicleState]
    objects: Callable[[], Sequence[RoadwayObject]]
    maneuver_planner: Any
    mobility_router: Any
    conflict_detector: Any
    tactical_lookup: Callable[[str], Any]
    replan: Callable[[str, str], None]
    speed_limit: Callable[[], SpeedLimitCommand | None]
    command: Callable[[], Any] = lambda: None
    engaged: Callable[[], bool] = lambda: True
    position: Callable[[], Any] = lambda: None
    http_client: Callable[[str], Any] | None = None
    cooperative: Callable[[str, float], None] = lambda bsm_id, data_stamp_s: None


def node_world(node: Any) -> PluginWorld:
    """The :class:`PluginWorld` of a guidance node: its host view, planner, router and detector;
    the plug-in manager and the planning cycle are looked up when called (built after this)."""
    host = node.host
    return PluginWorld(node.params.plugin_params, lambda: host.route, lambda: host.vehicle, lambda: host.objects,
                       node.maneuver_planner, node.mobility_router, node.conflict_detector,
                       lambda other: node.plugin_manager.tactical(other),
                       lambda plugin, reason: node.cycle.request_replan(plugin, reason),
                       lambda: host.speed_limit, lambda: node.last_command,
                       lambda: node.state_machine.state is GuidanceState.ENGAGED,
                       lambda: host.position, lambda url: node_http_client(node, url),
                       lambda bsm_id, stamp: node.safety.declare_cooperative(bsm_id, stamp))


def node_http_client(node: Any, url: str) -> Any:
    """A plug-in's HTTP client over the guidance node (``http_link.make_http_client``):
    cellular frames through the vehicle's comms topics, or httpx with its answers handed to
    the node's executor."""
    from carma.environment.v2x.http_link import make_http_client

    executor = node.context.executor
    return make_http_client(url, node, lambda callback, result: executor.call_soon_threadsafe(callback, result))


class _NodeUi:
    def __init__(self, node: HostNode, source: str) -> None:
        self._node = node
        self._source = source

    def instruct(self, text: str, kind: InstructionType = InstructionType.INFO,
                 action: InstructionAction = InstructionAction.NONE) -> None:
        self._node.instruct(text, kind, action, source=self._source)


class _NodePublisher:
    def __init__(self, publisher: Any) -> None:
        self._publisher = publisher

    def publish(self, msg: Any) -> None:
        self._publisher.publish(msg)


class _NodePubSub:
    """Plug-in pub/sub over the guidance node (names resolve under /<veh>/guidance)."""

    def __init__(self, node: HostNode, plugin: str) -> None:
        self._node = node
        self._plugin = plugin

    def publisher(self, msg_type: type, topic: str) -> _NodePublisher:
        return _NodePublisher(self._node.create_publisher(msg_type, topic))

    def vehicle_topic(self, relative: str) -> str:
        return names.join(self._node.vehicle_ns, relative.lstrip("/"))

    def subscribe(self, msg_type: type, topic: str, callback: Callable[[Any], None]) -> None:
        node, plugin = self._node, self._plugin

        def guarded(msg: Any) -> None:
            try:
                callback(msg)
            except Exception as exc:  # plug-in code must not break the node
                node.log.error(f"plug-in {plugin}: subscription callback on {topic} raised {exc!r}")

        node.create_subscription(msg_type, topic, guarded)


class _PluginLog:
    def __init__(self, node: HostNode, plugin: str) -> None:
        self._log = node.log
        self._prefix = f"[{plugin}] "

    def debug(self, msg: str) -> None:
        self._log.debug(self._prefix + msg)

    def info(self, msg: str) -> None:
        self._log.info(self._prefix + msg)

    def warning(self, msg: str) -> None:
        self._log.warn(self._prefix + msg)

    warn = warning

    def error(self, msg: str) -> None:
        self._log.error(self._prefix + msg)


def plugin_services(node: HostNode, world: PluginWorld, name: str) -> PluginServices:
    """The service locator of plug-in ``name``: its own params, the node's clock, guidance's
    knowledge and components, and adapters over the node."""

    def alert(level: AlertLevel, text: str) -> None:
        node.raise_alert(int(level), f"{name}: {text}")

    return PluginServices(
        name=name,
        params=dict(world.params.get(name, {})),
        clock=node.now,
        route_provider=world.route,
        vehicle_state_provider=world.vehicle,
        roadway_provider=world.objects,
        maneuver_planner=world.maneuver_planner,
        mobility_router=world.mobility_router,
        conflict_detector=world.conflict_detector,
        ui=_NodeUi(node, f"{node.fqn}/{name}"),
        pubsub=_NodePubSub(node, name),
        tactical_lookup=world.tactical_lookup,
        alert=alert,
        replan_requester=lambda reason: world.replan(name, reason),
        speed_limit_provider=world.speed_limit,
        log=_PluginLog(node, name),
        command_provider=world.command,
        engaged_provider=world.engaged,
        host_position_provider=world.position,
        cooperative_sink=world.cooperative,
        **({} if world.http_client is None else {"http_client_factory": world.http_client}),
    )


def activation_response(manager: PluginManager, name: str, activated: bool) -> Any:
    """Answer ``set_plugin_activation``: (de)activate plug-in ``name``, or say why not."""
    Response = carma_msgs.SetPluginActivation.Response
    try:
        problem = manager.set_activation(name, activated)
    except GuidanceError as exc:
        return Response(success=False, message=str(exc))
    if problem:
        return Response(success=False, message=problem)
    return Response(success=True, message=f"{name} {'activated' if activated else 'deactivated'}")


def plugins_response(manager: PluginManager) -> Any:
    """Answer ``get_plugins``: every loaded plug-in and its state."""
    return carma_msgs.GetPlugins.Response(plugins=[
        carma_msgs.PluginInfo(name=i.name, version=i.version, description=i.description, state=i.state.value,
                              activated=i.activated, available=i.available, required=i.required,
                              strategic=i.strategic, tactical=i.tactical, fault=i.fault)
        for i in manager.infos()])


def plugin_alert(node: HostNode, level: AlertLevel, text: str) -> None:
    """What the plug-in manager reports about a plug-in (load failures, faults, lateness):
    logged as a warning and raised as a SystemAlert of ``level``."""
    node.log.warn(text)
    node.raise_alert(int(level), text)
