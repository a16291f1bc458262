"""What the router sends can be read by a real CARMA vehicle.

CARMA's decoder (MobilityRequest_Message.cpp, MobilityResponse_Message.cpp) dereferences
the OPTIONAL trajectoryStart, trajectory and expiration of a request and reason and repeat
of a response without checking them, so every message the router builds carries them, on
the wire too (through the v2x conversion and the J2735 codec).
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from carma.environment.v2x import J2735Codec, convert
from carma.guidance.conflict_detector import ConflictDetector
from carma.guidance.mobility_router import (
    CarmaMobilityMessages,
    MobilityAnswer,
    MobilityOutbox,
    MobilityRouter,
    MobilityRouterConfig,
    MobilityRouterError,
    PathGeometry,
    RequestDecision,
    ResponseReason,
    ResponseRepeat,
)
from carma.msgs import carma_msgs

HOST = "HOST-1"
OTHER = "OTHER-2"
STRATEGY = "Carma/LaneChange"
NOW = 1_700_000_000.0  # epoch seconds, as on a real vehicle


class Sent:
    def __init__(self) -> None:
        self.requests: list[Any] = []
        self.responses: list[Any] = []
        self.paths: list[Any] = []

    def outbox(self) -> MobilityOutbox:
        return MobilityOutbox(self.requests.append, self.responses.append, self.paths.append)


def to_ecef(downtrack_m: float, crosstrack_m: float) -> tuple[float, float, float]:
    return (1_100_000.0 + downtrack_m, -4_800_000.0 + crosstrack_m, 4_000_000.0)


def to_route_space(xyz: Any) -> tuple[float, float]:
    return (xyz[0] - 1_100_000.0, xyz[1] + 4_800_000.0)


def make_router(sent: Sent) -> MobilityRouter:
    return MobilityRouter(MobilityRouterConfig(host_static_id=HOST, host_bsm_id="0A0B0C0D"), sent.outbox(),
                          CarmaMobilityMessages(), ConflictDetector(), to_route_space=to_route_space,
                          to_ecef=to_ecef)


@pytest.fixture(scope="module")
def codec() -> J2735Codec:
    return J2735Codec()


def on_the_wire(codec: J2735Codec, message_id: int, msg: Any) -> dict[str, Any]:
    to_raw = convert.request_to_raw if message_id == 240 else convert.response_to_raw
    return codec.decode(codec.encode({"messageId": message_id, "value": to_raw(msg)}))["value"]["body"]


@pytest.mark.parametrize("with_path", [True, False], ids=["with-path", "without-path"])
def test_every_request_carries_trajectory_and_expiration(codec: J2735Codec, with_path: bool) -> None:
    sent = Sent()
    router = make_router(sent)
    path = [(NOW + 0.1 * i, 10.0 + 2.5 * i, 0.0) for i in range(30)] if with_path else None
    router.request(STRATEGY, carma_msgs.MobilityRequest.PLAN_CHANGE_LANE_LEFT, NOW, path=path, params="to:1",
                   timeout_s=2.0)
    (request,) = sent.requests
    assert request.has_trajectory and request.has_expiration
    assert request.expiration_ms == round((NOW + 2.0) * 1000)
    assert (len(request.trajectory) > 0) is with_path
    body = on_the_wire(codec, 240, request)
    assert {"trajectoryStart", "trajectory", "expiration"} <= set(body)
    assert body["expiration"] == f"{round((NOW + 2.0) * 1000):019d}"
    assert body["planType"] == "changingLanesToTheLeft"
    assert (len(body["trajectory"]) > 0) is with_path


def test_request_expiration_follows_the_router_timeout_by_default() -> None:
    sent = Sent()
    router = make_router(sent)
    router.request(STRATEGY, 1, NOW, params="to:1")
    assert sent.requests[0].expiration_ms == round((NOW + router.config.request_timeout_s) * 1000)


def test_request_without_explicit_expiration_from_the_message_builder() -> None:
    msg = CarmaMobilityMessages().make_request(HOST, "0A0B0C0D", OTHER, "p" * 36, STRATEGY, 2, 0, "", None, NOW)
    assert msg.has_expiration and msg.expiration_ms > round(NOW * 1000)
    assert msg.has_trajectory and list(msg.trajectory) == []


def _incoming_request(plan_id: str = "11111111-2222-4333-8aaa-111111111111") -> Any:
    return CarmaMobilityMessages().make_request(OTHER, "01020304", HOST, plan_id, STRATEGY, 2, 10, "x", None,
                                                NOW, expiration_s=NOW + 1.0)


@pytest.mark.parametrize(("verdict", "accepted", "reason", "repeat", "wire"), [
    (True, True, ResponseReason.ACCEPTED, ResponseRepeat.UNKNOWN, ("accepted", "unknown")),
    (False, False, ResponseReason.OTHER, ResponseRepeat.REQUEST_AGAIN, ("other", "requestAgain")),
    (MobilityAnswer.NACK, False, ResponseReason.OTHER, ResponseRepeat.REQUEST_AGAIN, ("other", "requestAgain")),
    (RequestDecision.nack(ResponseReason.SAFETY_VIOLATION, repeat=ResponseRepeat.NEVER_REQUEST_AGAIN), False,
     ResponseReason.SAFETY_VIOLATION, ResponseRepeat.NEVER_REQUEST_AGAIN, ("safetyViolation", "neverRequestAgain")),
], ids=["ack", "nack-bool", "nack-answer", "nack-never"])
def test_every_response_carries_reason_and_repeat(codec: J2735Codec, verdict: Any, accepted: bool,
                                                  reason: ResponseReason, repeat: ResponseRepeat,
                                                  wire: tuple[str, str]) -> None:
    sent = Sent()
    router = make_router(sent)
    router.register_request_handler(STRATEGY, lambda request, conflicts: verdict)
    router.handle_request(_incoming_request(), NOW)
    (response,) = sent.responses
    assert (response.is_accepted, response.reason, response.repeat) == (accepted, reason, repeat)
    assert response.reason != carma_msgs.MobilityResponse.REASON_NONE
    assert response.repeat != carma_msgs.MobilityResponse.REPEAT_NONE
    body = on_the_wire(codec, 241, response)
    assert (body["reason"], body["repeat"]) == wire
    assert body["planType"] == "changingLanesToTheRight"


def test_a_request_without_path_reads_back_as_having_none(codec: J2735Codec) -> None:
    sent = Sent()
    router = make_router(sent)
    router.request(STRATEGY, 1, NOW, params="to:1")
    raw = convert.request_to_raw(sent.requests[0])
    back = convert.request_from_raw(codec.decode(codec.encode({"messageId": 240, "value": raw}))["value"], NOW)
    assert not back.has_trajectory
    assert CarmaMobilityMessages().geometry(back) is None


def test_a_request_with_path_reads_back_with_its_geometry(codec: J2735Codec) -> None:
    sent = Sent()
    router = make_router(sent)
    path = [(NOW + 0.1 * i, 10.0 + 2.5 * i, 0.0) for i in range(10)]  # 25 m/s
    router.request(STRATEGY, 1, NOW, params="to:1", path=path)
    raw = convert.request_to_raw(sent.requests[0])
    back = convert.request_from_raw(codec.decode(codec.encode({"messageId": 240, "value": raw}))["value"], NOW)
    geometry = CarmaMobilityMessages().geometry(back)
    assert isinstance(geometry, PathGeometry)
    assert np.allclose(geometry.offsets_m[:, 0], 2.5, atol=0.011)


@pytest.mark.parametrize("params", ["", "x", "é" * 3, "p" * 1001], ids=["empty", "one-char", "non-ascii", "too-long"])
def test_params_the_wire_cannot_carry_are_refused_at_the_call(params: str) -> None:
    sent = Sent()
    router = make_router(sent)
    with pytest.raises(MobilityRouterError, match="params must be 2..1000 ASCII characters"):
        router.request(STRATEGY, 1, NOW, params=params)
    assert sent.requests == [] and router.pending_plan_ids() == []
