"""Guidance's mobility router on the Message node's topics.

The router reads ``<env>/mobility_{request,response,path,operation}_inbound`` and writes
``..._outbound`` (``env`` is ``/<veh>/environment``); the Message node fills hostBSMId
(``host_bsm_id`` ""), so the router never needs the BSM id in use.  Paths are located on
the active route, which must carry geometry (a :class:`RouteAdapter`).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from carma.guidance.conflict_detector import ConflictDetector
from carma.guidance.messages import MOBILITY_KINDS
from carma.guidance.mobility_router import (
    CarmaMobilityMessages,
    MobilityOutbox,
    MobilityRouter,
    MobilityRouterConfig,
)
from carma.guidance.plugins.route import RouteView
from carma.guidance.route_view import RouteAdapter, RouteConversionError
from carma.msgs import topics

__all__ = ["make_mobility_router"]


def make_mobility_router(node: Any, vehicle_ns: str, static_id: str, request_timeout_s: float, path_period_s: float,
                         conflict_detector: ConflictDetector, route: Callable[[], RouteView | None],
                         rng: np.random.Generator) -> MobilityRouter:
    """A :class:`MobilityRouter` wired to ``node``'s publishers and subscriptions of vehicle
    ``vehicle_ns`` (the topic table's mobility topics).

    ``route()`` is the route being followed now; a malformed inbound message is logged
    and dropped, a handler that raises is logged.
    """
    pubs = {kind: node.create_publisher(msg_type, topics.MOBILITY_OUTBOUND[kind].under(vehicle_ns))
            for kind, msg_type in MOBILITY_KINDS}
    outbox = MobilityOutbox(pubs["request"].publish, pubs["response"].publish, pubs["path"].publish,
                            pubs["operation"].publish)
    config = MobilityRouterConfig(host_static_id=static_id, host_bsm_id="", request_timeout_s=request_timeout_s,
                                  path_period_s=path_period_s)

    def to_route_space(ecef_xyz: tuple[float, float, float]) -> tuple[float, float]:
        current = route()
        if not isinstance(current, RouteAdapter):
            raise RouteConversionError("no active route with geometry to locate mobility paths on")
        return current.to_route_space(ecef_xyz)

    def to_route_space_many(ecef_m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        current = route()
        if not isinstance(current, RouteAdapter):
            raise RouteConversionError("no active route with geometry to locate mobility paths on")
        return current.to_route_space_many(ecef_m)

    def to_ecef(downtrack_m: float, crosstrack_m: float) -> tuple[float, float, float]:
        current = route()
        if not isinstance(current, RouteAdapter):
            raise RouteConversionError("no active route with geometry to place the host path on")
        return current.to_ecef(downtrack_m, crosstrack_m)

    def to_ecef_many(downtrack_m: np.ndarray, crosstrack_m: np.ndarray) -> np.ndarray:
        current = route()
        if not isinstance(current, RouteAdapter):
            raise RouteConversionError("no active route with geometry to place the host path on")
        return current.to_ecef_many(downtrack_m, crosstrack_m)

    def on_handler_error(strategy: str, exc: Exception) -> None:
        node.log.error(f"mobility handler for {strategy} raised {type(exc).__name__}: {exc}")

    router = MobilityRouter(config, outbox, CarmaMobilityMessages(), conflict_detector,
                            to_route_space=to_route_space, to_ecef=to_ecef, rng=rng, on_handler_error=on_handler_error,
                            to_route_space_many=to_route_space_many, to_ecef_many=to_ecef_many)
    handlers = {"request": router.handle_request, "response": router.handle_response,
                "path": router.handle_path, "operation": router.handle_operation}
    for kind, msg_type in MOBILITY_KINDS:
        node.create_subscription(msg_type, topics.MOBILITY_INBOUND[kind].under(vehicle_ns),
                                 _inbound(node, kind, handlers[kind]))
    return router


def _inbound(node: Any, kind: str, handle: Callable[[Any, float], Any]) -> Callable[[Any], None]:
    def on_message(msg: Any) -> None:
        try:
            handle(msg, node.now())
        except Exception as exc:  # a malformed message must not break guidance
            sender = getattr(getattr(msg, "m_header", None), "sender_id", "?")
            node.log.warn(f"mobility {kind} from {sender} dropped: {exc}")

    return on_message
