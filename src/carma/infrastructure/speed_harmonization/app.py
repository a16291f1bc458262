"""The speed harmonization server as a simulated infrastructure app (``speed_harmonization``).

In a deterministic simulation the server is a node of the infrastructure node that hosts it
(``/<infra id>/speed_harmonization``).  It hears what the node's cellular driver receives
(``/<infra id>/drivers/comms/inbound``), answers every HTTP/1.1 request frame
(:data:`carma.environment.v2x.http_link.PSID_HTTP`) with the same service core the real server
uses (:func:`api.dispatch` at the node's clock) and sends the HTTP/1.1 response back to the
sender over the cellular link (``/<infra id>/drivers/comms/outbound``, ``peer_id`` = the
sender), echoing the request id header.  The world's cellular model carries both ways.

:func:`speed_harmonization_app` is the factory the infrastructure seam calls
(``InfrastructureAppFactory``: ``(ctx, spec, params)``); ``params`` are the keys of
:class:`ServiceParams`, validated here, so a bad key fails the scenario load with a line that
names the infrastructure id and the app.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from carma.core import Node
from carma.core.params import to_plain, validate_params
from carma.environment.v2x.http_link import (
    PSID_HTTP,
    REQUEST_ID_HEADER,
    HttpCodecError,
    HttpResponse,
    decode_request,
    encode_response,
)
from carma.infrastructure.speed_harmonization.api import dispatch
from carma.infrastructure.speed_harmonization.corridor import load_corridor
from carma.infrastructure.speed_harmonization.errors import SpeedHarmonizationError
from carma.infrastructure.speed_harmonization.service import ServiceParams, SpeedHarmonizationService
from carma.msgs import carma_msgs, header, topics

__all__ = ["APP_NAME", "SpeedHarmonizationNode", "speed_harmonization_app", "build_service"]

#: The app's registry name (entry point group ``carma.infrastructure_apps``).
APP_NAME = "speed_harmonization"


def build_service(params: dict[str, Any] | ServiceParams | None, source: str) -> SpeedHarmonizationService:
    """The service of validated ``params`` (raises ConfigError / SpeedHarmonizationError naming ``source``)."""
    if not isinstance(params, ServiceParams):
        params = validate_params(ServiceParams, dict(params or {}), source)
    try:
        corridor = load_corridor(params.route)
    except SpeedHarmonizationError as exc:
        raise SpeedHarmonizationError(f"{source}: {exc}") from None
    return SpeedHarmonizationService(params, corridor)


class SpeedHarmonizationNode(Node):
    """Answers HTTP/1.1 request frames on the infrastructure node's cellular link."""

    def __init__(self, context: Any, name: str, namespace: str = "/", params: Any = None, *,
                 service: SpeedHarmonizationService, **kwargs: Any) -> None:
        super().__init__(context, name, namespace, params, **kwargs)
        self.service = service
        #: Frames that were not HTTP requests this app could parse.
        self.bad_frames = 0
        self.responses = 0

    def on_configure(self) -> None:
        ns = self.vehicle_ns
        self._out = self.create_publisher(carma_msgs.V2xFrame, topics.COMMS_OUTBOUND.under(ns))
        self.create_subscription(carma_msgs.V2xFrame, topics.COMMS_INBOUND.under(ns), self._on_frame)

    def _on_frame(self, frame: Any) -> None:
        if frame.psid != PSID_HTTP or frame.channel != "cellular" or not frame.peer_id:
            return
        now = self.now()
        try:
            request = decode_request(bytes(np.asarray(frame.payload, dtype=np.uint8)))
        except HttpCodecError as exc:
            self.bad_frames += 1
            self.service.count_error(400)
            self.log.warn(f"unparsable HTTP frame from {frame.peer_id}: {exc}")
            return
        reply = dispatch(self.service, request.method, request.path, request.body, now)
        headers = list(reply.headers)
        rid = request.header(REQUEST_ID_HEADER)
        if rid is not None:
            headers.append((REQUEST_ID_HEADER, rid))
        payload = encode_response(HttpResponse(reply.status, tuple(headers), reply.body_bytes()))
        self.responses += 1
        self._out.publish(carma_msgs.V2xFrame(header=header(now), psid=PSID_HTTP, channel="cellular",
                                              peer_id=frame.peer_id,
                                              payload=np.frombuffer(payload, dtype=np.uint8)))

    def report(self) -> dict[str, Any]:
        """The server's counters and slow-zone estimate now (for scenario reports)."""
        out = self.service.snapshot(self.now())
        out["bad_frames"] = self.bad_frames
        out["params"] = to_plain(self.service.params)
        return out


def speed_harmonization_app(ctx: Any, spec: Any, params: dict[str, Any]) -> None:
    """Add the server node to infrastructure node ``spec.id`` (``/<spec.id>/speed_harmonization``)."""
    source = f"infrastructure {spec.id!r} app {APP_NAME!r}"
    service = build_service(params, source)
    ctx.add_node(SpeedHarmonizationNode, APP_NAME, f"/{spec.id}", service=service)


#: The seam validates a scenario's app parameters against this when the scenario loads.
speed_harmonization_app.Params = ServiceParams  # type: ignore[attr-defined]
