"""The operator and observer UI's server side: a rosbridge v2 websocket server.

- :mod:`carma.ui.protocol`: the protocol's operations, parsed and validated, and encoders;
- :mod:`carma.ui.auth`: roles (observer, operator), the operator token, read-only services;
- :mod:`carma.ui.rosapi`: the rosapi services standard clients call, from the graph;
- :mod:`carma.ui.bridge`: the operations carried out on a context (its executor thread);
- :mod:`carma.ui.server`: the websocket server on its own thread (bounded queues, limits);
- :mod:`carma.ui.service`: all of it on one context (``carma sim run NAME --ui``, ``carma ui``).

Like ``sim`` and ``report``, ``ui`` sits beside the vehicle stack and talks to it through
topics and services only.  See docs/UI.md.
"""

from __future__ import annotations

from carma.core.lazy import lazy_exports

__all__ = ["Bridge", "BridgeServer", "UiService", "Authenticator", "Role"]

_WHERE = {
    "Bridge": "carma.ui.bridge",
    "BridgeServer": "carma.ui.server",
    "UiService": "carma.ui.service",
    "Authenticator": "carma.ui.auth",
    "Role": "carma.ui.auth",
}

__getattr__, __dir__ = lazy_exports(__name__, _WHERE, __all__)
