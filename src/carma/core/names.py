"""ROS-style names: ``/abs/name``, ``relative`` (under the node's namespace) and ``~/private``
(under the node's own fully qualified name)."""

from __future__ import annotations

import re

from carma.core.errors import CarmaError

__all__ = ["NameError", "join", "resolve", "validate_namespace", "validate_node_name", "vehicle_of",
           "vehicle_namespace"]

_TOKEN = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")


class NameError(CarmaError):  # noqa: A001 - the ROS term
    """A topic, service, node or namespace name is malformed."""


def _check_tokens(name: str, what: str) -> None:
    for token in name.strip("/").split("/"):
        if token and not _TOKEN.match(token):
            raise NameError(f"{what} {name!r}: token {token!r} must be letters, digits or '_' "
                            "and not start with a digit")
    if "//" in name:
        raise NameError(f"{what} {name!r}: empty token")


def validate_namespace(namespace: str) -> str:
    """Normalise a namespace to ``/a/b`` (``/`` for the root)."""
    if not namespace:
        return "/"
    if not namespace.startswith("/"):
        namespace = "/" + namespace
    namespace = namespace.rstrip("/") or "/"
    _check_tokens(namespace, "namespace")
    return namespace


def validate_node_name(name: str) -> str:
    if not _TOKEN.match(name or ""):
        raise NameError(f"node name {name!r} must be letters, digits or '_' and not start with a digit")
    return name


def join(namespace: str, name: str) -> str:
    return f"{namespace.rstrip('/')}/{name}" if namespace != "/" else f"/{name}"


def resolve(name: str, namespace: str, node_name: str) -> str:
    """Fully qualified form of a topic or service name used by a node."""
    if not name:
        raise NameError("empty topic or service name")
    if name.startswith("/"):
        full = name
    elif name == "~" or name.startswith("~/"):
        full = join(join(namespace, node_name), name[2:]) if len(name) > 1 else join(namespace, node_name)
    else:
        full = join(namespace, name)
    full = full.rstrip("/")
    _check_tokens(full, "name")
    return full


def vehicle_of(namespace: str) -> str:
    """The vehicle a node in ``namespace`` belongs to: the namespace's first token
    (``/veh1/environment`` -> ``veh1``); ``""`` for a node at the root (the world, tools)."""
    return namespace.strip("/").split("/", 1)[0]


def vehicle_namespace(namespace: str) -> str:
    """The vehicle's namespace (``/veh1/environment`` -> ``/veh1``; ``/`` at the root)."""
    vehicle = vehicle_of(namespace)
    return f"/{vehicle}" if vehicle else "/"
