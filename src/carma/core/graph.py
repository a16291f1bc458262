"""The graph registry (the seed's ROS Master role): every node, topic and service known
to a context, with types and endpoints.  Transports that span processes (Zenoh) also
announce the local graph so that ``carma node list`` sees other processes."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

__all__ = ["Graph", "NodeEntry", "TopicEntry", "ServiceEntry"]


@dataclass
class TopicEntry:
    name: str
    type: str
    publishers: list[str] = field(default_factory=list)
    subscribers: list[str] = field(default_factory=list)


@dataclass
class ServiceEntry:
    name: str
    type: str
    servers: list[str] = field(default_factory=list)
    clients: list[str] = field(default_factory=list)


@dataclass
class NodeEntry:
    name: str
    state: str = "unconfigured"
    publishers: dict[str, str] = field(default_factory=dict)   # topic -> type
    subscriptions: dict[str, str] = field(default_factory=dict)
    services: dict[str, str] = field(default_factory=dict)
    clients: dict[str, str] = field(default_factory=dict)


class Graph:
    """Registry of one context.  Listeners hear every change (the Zenoh transport uses this
    to keep liveliness tokens in step)."""

    def __init__(self) -> None:
        self.nodes: dict[str, NodeEntry] = {}
        self.topics: dict[str, TopicEntry] = {}
        self.services: dict[str, ServiceEntry] = {}
        self._listeners: list[Callable[[str, str, str, str], None]] = []

    def add_listener(self, listener: Callable[[str, str, str, str], None]) -> None:
        """``listener(event, kind, node, name_and_type)`` for add/remove of endpoints."""
        self._listeners.append(listener)

    def _notify(self, event: str, kind: str, node: str, name: str, type_: str) -> None:
        for listener in self._listeners:
            listener(event, kind, node, f"{name}\t{type_}")

    def add_node(self, name: str) -> NodeEntry:
        if name in self.nodes:
            from carma.core.names import NameError
            raise NameError(f"a node named {name} already exists in this context")
        entry = self.nodes[name] = NodeEntry(name)
        self._notify("add", "node", name, name, "")
        return entry

    def remove_node(self, name: str) -> None:
        entry = self.nodes.pop(name, None)
        if entry is None:
            return
        for topic in list(entry.publishers):
            self._drop(self.topics, topic, "publishers", name)
        for topic in list(entry.subscriptions):
            self._drop(self.topics, topic, "subscribers", name)
        for service in list(entry.services):
            self._drop(self.services, service, "servers", name)
        for service in list(entry.clients):
            self._drop(self.services, service, "clients", name)
        self._notify("remove", "node", name, name, "")

    def set_state(self, node: str, state: str) -> None:
        if node in self.nodes:
            self.nodes[node].state = state

    @staticmethod
    def _drop(table: dict, name: str, attr: str, node: str) -> None:
        entry = table.get(name)
        if entry is None:
            return
        members = getattr(entry, attr)
        if node in members:
            members.remove(node)
        if not any(getattr(entry, a) for a in ("publishers", "subscribers", "servers", "clients")
                   if hasattr(entry, a)):
            del table[name]

    def add_endpoint(self, kind: str, node: str, name: str, type_: str) -> None:
        """kind: publisher, subscription, service or client."""
        entry = self.nodes[node]
        if kind in ("publisher", "subscription"):
            topic = self.topics.setdefault(name, TopicEntry(name, type_))
            (topic.publishers if kind == "publisher" else topic.subscribers).append(node)
            (entry.publishers if kind == "publisher" else entry.subscriptions)[name] = type_
        else:
            service = self.services.setdefault(name, ServiceEntry(name, type_))
            (service.servers if kind == "service" else service.clients).append(node)
            (entry.services if kind == "service" else entry.clients)[name] = type_
        self._notify("add", kind, node, name, type_)

    def remove_endpoint(self, kind: str, node: str, name: str) -> None:
        entry = self.nodes.get(node)
        if entry is None:
            return
        table = {"publisher": entry.publishers, "subscription": entry.subscriptions,
                 "service": entry.services, "client": entry.clients}[kind]
        type_ = table.pop(name, "")
        if kind in ("publisher", "subscription"):
            self._drop(self.topics, name, "publishers" if kind == "publisher" else "subscribers", node)
        else:
            self._drop(self.services, name, "servers" if kind == "service" else "clients", node)
        self._notify("remove", kind, node, name, type_)
