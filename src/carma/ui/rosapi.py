"""The rosapi services that standard rosbridge clients call, answered from the graph.

roslibpy's ``get_topics``, ``get_topic_type``, ``get_services``, ``get_service_type``,
``get_nodes`` (and roslibjs' equivalents) call these; the request and response shapes are
ROS 2 rosapi's (``rosapi_msgs/srv/*``)::

    /rosapi/topics             {}                -> {"topics": [...], "types": [...]}
    /rosapi/topic_type         {"topic": T}      -> {"type": "carma_msgs/msg/HostState"}  ("" if unknown)
    /rosapi/topics_for_type    {"type": M}       -> {"topics": [...]}
    /rosapi/services           {}                -> {"services": [...]}
    /rosapi/service_type       {"service": S}    -> {"type": "carma_msgs/srv/SetGuidanceEngaged"}
    /rosapi/services_for_type  {"type": V}       -> {"services": [...]}
    /rosapi/nodes              {}                -> {"nodes": [...]}
    /rosapi/node_details       {"node": N}       -> {"subscribing": [...], "publishing": [...], "services": [...]}
    /rosapi/get_time           {}                -> {"time": {"sec", "nanosec", "secs", "nsecs"}}
    /rosapi/topics_and_raw_types {}              -> {"topics", "types", "typedefs_full_text"}

``topics_and_raw_types`` gives each type's full ros2msg definition (dependencies after
``MSG:`` separators, as in MCAP schemas): what tools that decode messages generically
(Foxglove's rosbridge connection) ask for first.

Names are sorted.  ``get_time`` gives the platform clock (simulated time in a simulation),
with both ROS 2 field names and the ROS 1 ones roslibpy's ``get_time`` reads.  Every rosapi
service only reads, so observers may call them.  A request with an unknown or mistyped
field is refused naming the field.
"""

from __future__ import annotations

import logging
import math
import threading
from dataclasses import dataclass, field
from typing import Any, Callable, Protocol

from carma.errors import CarmaError

__all__ = ["GraphView", "LocalGraphView", "SnapshotGraphView", "NodeDetails", "Rosapi", "RosapiError",
           "ROSAPI_TYPES"]

_log = logging.getLogger("carma.ui.rosapi")


class RosapiError(CarmaError):
    """A rosapi request that does not fit the service's request shape."""


@dataclass
class NodeDetails:
    publishing: list[str] = field(default_factory=list)
    subscribing: list[str] = field(default_factory=list)
    services: list[str] = field(default_factory=list)


class GraphView(Protocol):
    """What rosapi reads: every topic and service with its type, every node's endpoints."""

    def topics(self) -> dict[str, str]: ...

    def services(self) -> dict[str, str]: ...

    def nodes(self) -> dict[str, NodeDetails]: ...


class LocalGraphView:
    """A context's own graph registry (:class:`carma.core.graph.Graph`); read it on the
    executor thread, which is the only one that changes it."""

    def __init__(self, graph: Any) -> None:
        self.graph = graph

    def topics(self) -> dict[str, str]:
        return {name: entry.type for name, entry in self.graph.topics.items()}

    def services(self) -> dict[str, str]:
        return {name: entry.type for name, entry in self.graph.services.items() if entry.servers}

    def nodes(self) -> dict[str, NodeDetails]:
        return {name: NodeDetails(sorted(e.publishers), sorted(e.subscriptions), sorted(e.services))
                for name, e in self.graph.nodes.items()}


class SnapshotGraphView:
    """The graph of a system in other processes, from ``snapshot()``: (kind, node, name, type)
    tuples as the Zenoh transport's ``graph_snapshot`` gives them (kinds ``node``,
    ``publisher``, ``subscription``, ``service``, ``client``).  A background thread refreshes
    it every ``refresh_s`` (the snapshot blocks for its timeout, so never on the executor);
    readers get the latest complete copy."""

    def __init__(self, snapshot: Callable[[], list[tuple[str, str, str, str]]], refresh_s: float = 1.0) -> None:
        if not refresh_s > 0:
            raise ValueError(f"refresh_s must be > 0 s, got {refresh_s!r}")
        self._snapshot = snapshot
        self.refresh_s = float(refresh_s)
        self._state: tuple[dict[str, str], dict[str, str], dict[str, NodeDetails]] = ({}, {}, {})
        self._stop = threading.Event()
        self.refresh()
        self._thread = threading.Thread(target=self._run, name="carma-ui-graph", daemon=True)
        self._thread.start()

    def refresh(self) -> None:
        topics: dict[str, str] = {}
        services: dict[str, str] = {}
        nodes: dict[str, NodeDetails] = {}
        for kind, node, name, type_ in self._snapshot():
            details = nodes.setdefault(node, NodeDetails())
            if kind in ("publisher", "subscription"):
                topics.setdefault(name, type_)
                (details.publishing if kind == "publisher" else details.subscribing).append(name)
            elif kind == "service":
                services[name] = type_
                details.services.append(name)
        for details in nodes.values():
            details.publishing.sort()
            details.subscribing.sort()
            details.services.sort()
        self._state = (topics, services, nodes)  # one reference swap: readers see a whole copy

    def _run(self) -> None:
        while not self._stop.wait(self.refresh_s):
            try:
                self.refresh()
            except Exception as exc:  # noqa: BLE001 - keep the last copy, try again
                _log.warning("graph refresh failed: %s: %s", type(exc).__name__, exc)

    def close(self) -> None:
        self._stop.set()

    def topics(self) -> dict[str, str]:
        return self._state[0]

    def services(self) -> dict[str, str]:
        return self._state[1]

    def nodes(self) -> dict[str, NodeDetails]:
        return self._state[2]


#: service name -> (type, request fields)
ROSAPI_TYPES: dict[str, tuple[str, tuple[str, ...]]] = {
    "/rosapi/topics": ("rosapi_msgs/srv/Topics", ()),
    "/rosapi/topic_type": ("rosapi_msgs/srv/TopicType", ("topic",)),
    "/rosapi/topics_for_type": ("rosapi_msgs/srv/TopicsForType", ("type",)),
    "/rosapi/services": ("rosapi_msgs/srv/Services", ()),
    "/rosapi/service_type": ("rosapi_msgs/srv/ServiceType", ("service",)),
    "/rosapi/services_for_type": ("rosapi_msgs/srv/ServicesForType", ("type",)),
    "/rosapi/nodes": ("rosapi_msgs/srv/Nodes", ()),
    "/rosapi/node_details": ("rosapi_msgs/srv/NodeDetails", ("node",)),
    "/rosapi/get_time": ("rosapi_msgs/srv/GetTime", ()),
    "/rosapi/topics_and_raw_types": ("rosapi_msgs/srv/TopicsAndRawTypes", ()),
}


class Rosapi:
    """Answers the rosapi services from a :class:`GraphView` and a clock."""

    def __init__(self, graph: GraphView, now: Callable[[], float]) -> None:
        self.graph = graph
        self.now = now
        self._definitions: dict[str, str] = {}  # type -> full definition text (they never change)

    @staticmethod
    def provides(service: str) -> bool:
        return service in ROSAPI_TYPES

    @staticmethod
    def service_type(service: str) -> str:
        return ROSAPI_TYPES[service][0]

    def services_with_types(self) -> dict[str, str]:
        """The platform's services plus these."""
        out = dict(self.graph.services())
        out.update({name: spec[0] for name, spec in ROSAPI_TYPES.items()})
        return out

    def call(self, service: str, args: dict | list) -> dict[str, Any]:
        """The response of one call; :class:`RosapiError` for a request that does not fit."""
        type_name, fields = ROSAPI_TYPES[service]
        if isinstance(args, list):
            if len(args) > len(fields):
                raise RosapiError(f"{service}: takes {len(fields)} argument(s), got {len(args)}")
            args = dict(zip(fields, args))
        unknown = sorted(set(args) - set(fields))
        if unknown:
            raise RosapiError(f"{service}: unknown field {unknown[0]!r} for {type_name}")
        for key in fields:
            value = args.get(key, "")
            if not isinstance(value, str):
                raise RosapiError(f"{service}: '{key}' must be a string, got {type(value).__name__}")
        return getattr(self, "_" + service.rsplit("/", 1)[1])(args)

    # ------------------------------------------------------------------ handlers
    def _topics(self, args: dict) -> dict[str, Any]:
        topics = sorted(self.graph.topics().items())
        return {"topics": [name for name, _ in topics], "types": [type_ for _, type_ in topics]}

    def _topic_type(self, args: dict) -> dict[str, Any]:
        return {"type": self.graph.topics().get(_absolute(args.get("topic", "")), "")}

    def _topics_for_type(self, args: dict) -> dict[str, Any]:
        wanted = _full_type(args.get("type", ""), "msg")
        return {"topics": sorted(n for n, t in self.graph.topics().items() if t == wanted)}

    def _services(self, args: dict) -> dict[str, Any]:
        return {"services": sorted(self.services_with_types())}

    def _service_type(self, args: dict) -> dict[str, Any]:
        return {"type": self.services_with_types().get(_absolute(args.get("service", "")), "")}

    def _services_for_type(self, args: dict) -> dict[str, Any]:
        wanted = _full_type(args.get("type", ""), "srv")
        return {"services": sorted(n for n, t in self.services_with_types().items() if t == wanted)}

    def _nodes(self, args: dict) -> dict[str, Any]:
        return {"nodes": sorted(self.graph.nodes())}

    def _node_details(self, args: dict) -> dict[str, Any]:
        details = self.graph.nodes().get(_absolute(args.get("node", "")), NodeDetails())
        return {"subscribing": details.subscribing, "publishing": details.publishing, "services": details.services}

    def _topics_and_raw_types(self, args: dict) -> dict[str, Any]:
        from carma import msgs

        topics = sorted(self.graph.topics().items())
        texts = self._definitions
        for _, type_ in topics:
            if type_ not in texts:
                try:
                    texts[type_] = msgs.definition_text(type_)
                except Exception:  # noqa: BLE001 - a type this process cannot describe: no text
                    texts[type_] = ""
        return {"topics": [n for n, _ in topics], "types": [t for _, t in topics],
                "typedefs_full_text": [texts[t] for _, t in topics]}

    def _get_time(self, args: dict) -> dict[str, Any]:
        t = self.now()
        sec = math.floor(t)
        nanosec = min(int(round((t - sec) * 1e9)), 999_999_999)
        return {"time": {"sec": sec, "nanosec": nanosec, "secs": sec, "nsecs": nanosec}}


def _absolute(name: str) -> str:
    return name if not name or name.startswith("/") else "/" + name


def _full_type(name: str, kind: str) -> str:
    """``pkg/Name`` -> ``pkg/<kind>/Name`` (the graph stores full names)."""
    parts = name.split("/")
    return f"{parts[0]}/{kind}/{parts[1]}" if len(parts) == 2 else name
