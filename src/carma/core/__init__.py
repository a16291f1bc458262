"""The node runtime: nodes, executors, clocks, parameters, the graph registry (the seed's
ROS Master role), the log topic (the Logger role) and transports.

Names are imported lazily so that ``carma.core.errors`` can be used anywhere without
pulling in the message definitions.
"""

from __future__ import annotations


from carma.core.lazy import lazy_exports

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


__getattr__, __dir__ = lazy_exports(__name__, _WHERE, __all__)
