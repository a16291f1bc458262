"""The node runtime: nodes, executors, clocks, parameters, the graph registry (the seed's
ROS Master role), the log topic (the Logger role) and transports.

Names are imported lazily so that ``carma.core.errors`` can be used anywhere without
pulling in the message definitions.
"""

from __future__ import annotations

from typing import Any

__all__ = [
    "Client",
    "Clock",
    "Context",
    "Future",
    "Node",
    "Publisher",
    "RealtimeExecutor",
    "ReplayClock",
    "SimClock",
    "SimExecutor",
    "Subscription",
    "Timer",
    "WallClock",
]

_WHERE = {
    "Client": "carma.core.node",
    "Future": "carma.core.node",
    "Node": "carma.core.node",
    "Publisher": "carma.core.node",
    "Subscription": "carma.core.node",
    "Timer": "carma.core.node",
    "Context": "carma.core.context",
    "Clock": "carma.core.clock",
    "SimClock": "carma.core.clock",
    "WallClock": "carma.core.clock",
    "ReplayClock": "carma.core.clock",
    "SimExecutor": "carma.core.executor",
    "RealtimeExecutor": "carma.core.executor",
}


def __getattr__(name: str) -> Any:
    module = _WHERE.get(name)
    if module is None:
        raise AttributeError(f"module 'carma.core' has no attribute {name!r}")
    import importlib

    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(__all__)
