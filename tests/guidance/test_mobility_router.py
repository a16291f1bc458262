"""Mobility router: filtering, ACK/NACK/no-response semantics, path publication."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pytest

from carma.guidance.conflict_detector import ConflictDetector, RoutePath
from carma.guidance.mobility_router import (
    MobilityAnswer,
    MobilityOutbox,
    MobilityRouter,
    MobilityRouterConfig,
    MobilityRouterError,
    PathGeometry,
    RequestDecision,
    RequestOutcome,
    ResponseReason,
    sample_host_path,
)

HOST = "HOST-1"
OTHER = "OTHER-2"
STRATEGY = "Carma/LaneChange"


# -- a minimal stand-in for the carma_msgs mobility types -------------------------------
@dataclass
class Msg:
    sender: str
    recipient: str
    plan_id: str = "plan-a"
    strategy: str = STRATEGY
    accepted: bool = False
    geometry: PathGeometry | None = None
    decision: RequestDecision | None = None
    expiration_s: float | None = None


class FakeMessages:
    def sender(self, msg: Msg) -> str:
        return msg.sender

    def recipient(self, msg: Msg) -> str:
        return msg.recipient

    def plan_id(self, msg: Msg) -> str:
        return msg.plan_id

    def strategy(self, msg: Msg) -> str:
        return msg.strategy

    def is_accepted(self, msg: Msg) -> bool:
        return msg.accepted

    def geometry(self, msg: Msg) -> PathGeometry | None:
        return msg.geometry

    def make_request(self, sender_id, sender_bsm_id, recipient_id, plan_id, strategy, plan_type, urgency, params,
                     geometry, now, *, expiration_s=None) -> Msg:
        return Msg(sender_id, recipient_id, plan_id, strategy, geometry=geometry, expiration_s=expiration_s)

    def make_response(self, request: Msg, sender_id: str, sender_bsm_id: str, decision: RequestDecision,
                      now: float) -> Msg:
        return Msg(sender_id, request.sender, request.plan_id, request.strategy,
                   decision.answer is MobilityAnswer.ACK, decision=decision)

    def make_path(self, sender_id: str, sender_bsm_id: str, plan_id: str, geometry: PathGeometry,
                  now: float) -> Msg:
        return Msg(sender_id, "UNSET", plan_id, "", geometry=geometry)


@dataclass
class Outbox:
    requests: list[Any] = field(default_factory=list)
    responses: list[Any] = field(default_factory=list)
    paths: list[Any] = field(default_factory=list)

    def make(self) -> MobilityOutbox:
        return MobilityOutbox(self.requests.append, self.responses.append, self.paths.append)


# Route space == ECEF x (downtrack) and y (crosstrack), for readable geometry.
def to_route_space(xyz):
    return (xyz[0], xyz[1])


def to_ecef(downtrack_m, crosstrack_m):
    return (downtrack_m, crosstrack_m, 0.0)


def straight(t0: float, d0: float, speed: float, cross: float, n: int = 60) -> RoutePath:
    t = t0 + 0.1 * np.arange(n)
    return RoutePath(t, d0 + speed * (t - t0), np.full(n, cross))


def geometry_of(path: RoutePath) -> PathGeometry:
    xyz = np.column_stack([path.downtrack_m, path.crosstrack_m, np.zeros(len(path))])
    return PathGeometry(tuple(xyz[0]), np.diff(xyz, axis=0), float(path.time_s[0]))


@pytest.fixture
def outbox() -> Outbox:
    return Outbox()


@pytest.fixture
def router(outbox: Outbox) -> MobilityRouter:
    return MobilityRouter(MobilityRouterConfig(host_static_id=HOST), outbox.make(), FakeMessages(),
                          ConflictDetector(), to_route_space=to_route_space, to_ecef=to_ecef)


# -- filtering -----------------------------------------------------------------------
@pytest.mark.parametrize(
    ("recipient", "delivered"),
    [(HOST, True), ("", True), ("UNSET", True), ("SOMEONE-ELSE", False)],
    ids=["unicast-to-host", "broadcast-empty", "broadcast-unset", "unicast-to-other"],
)
def test_requests_are_filtered_by_recipient(router: MobilityRouter, recipient: str, delivered: bool) -> None:
    seen = []
    router.register_request_handler(STRATEGY, lambda req, conflicts: seen.append(req))
    router.handle_request(Msg(OTHER, recipient), now=0.0)
    assert (len(seen) == 1) is delivered


def test_own_messages_are_dropped(router: MobilityRouter) -> None:
    seen = []
    router.register_request_handler(STRATEGY, lambda req, conflicts: seen.append(req))
    router.handle_request(Msg(HOST, ""), now=0.0)
    assert seen == [] and router.stats.dropped_own == 1


def test_requests_route_by_strategy(router: MobilityRouter) -> None:
    lane, platoon = [], []
    router.register_request_handler(STRATEGY, lambda r, c: lane.append(r))
    router.register_request_handler("Carma/Platooning", lambda r, c: platoon.append(r))
    router.handle_request(Msg(OTHER, "", strategy="Carma/Platooning"), now=0.0)
    assert (len(lane), len(platoon)) == (0, 1)


def test_unhandled_strategy_gets_no_answer(router: MobilityRouter, outbox: Outbox) -> None:
    assert router.handle_request(Msg(OTHER, HOST, strategy="Carma/Unknown"), now=0.0) is None
    assert outbox.responses == [] and router.stats.unhandled == 1


def test_operations_route_by_strategy(router: MobilityRouter) -> None:
    seen = []
    router.register_operation_handler("Carma/Platooning", seen.append)
    router.handle_operation(Msg(OTHER, "", strategy="Carma/Platooning"), now=0.0)
    router.handle_operation(Msg(OTHER, "NOT-ME", strategy="Carma/Platooning"), now=0.0)
    assert len(seen) == 1


# -- answering incoming requests -----------------------------------------------------
@pytest.mark.parametrize(
    ("decision", "sent", "accepted"),
    [(RequestDecision.ack(), 1, True), (RequestDecision.nack(), 1, False),
     (RequestDecision.no_response(), 0, None), (MobilityAnswer.ACK, 1, True), (None, 0, None)],
    ids=["ack", "nack", "no-response", "bare-answer", "none-means-no-response"],
)
def test_handler_decides_the_answer(router: MobilityRouter, outbox: Outbox, decision, sent, accepted) -> None:
    router.register_request_handler(STRATEGY, lambda r, c: decision)
    router.handle_request(Msg(OTHER, HOST, plan_id="p1"), now=0.0)
    assert len(outbox.responses) == sent
    if sent:
        response = outbox.responses[0]
        assert (response.accepted, response.recipient, response.plan_id, response.sender) == (accepted, OTHER, "p1", HOST)


@pytest.mark.parametrize(
    ("value", "conflicting", "answer", "reason"),
    [(True, False, MobilityAnswer.ACK, ResponseReason.ACCEPTED),
     (False, True, MobilityAnswer.NACK, ResponseReason.PLAN_CONFLICT),
     (False, False, MobilityAnswer.NACK, ResponseReason.OTHER)],
    ids=["true-acks", "false-with-conflict", "false-without-conflict"],
)
def test_plugin_style_bool_answers(router: MobilityRouter, outbox: Outbox, value, conflicting, answer,
                                   reason) -> None:
    router.set_host_plan(straight(0.0, 0.0, 20.0, 0.0), now=0.0)
    router.register_request_handler(STRATEGY, lambda r, c: value)
    cross = 0.0 if conflicting else 3.7
    decision = router.handle_request(Msg(OTHER, HOST, geometry=geometry_of(straight(0.0, 5.0, 20.0, cross))), 0.0)
    assert (decision.answer, decision.reason) == (answer, reason)


def test_request_builds_message_with_route_space_path(router: MobilityRouter, outbox: Outbox) -> None:
    outcomes: list[RequestOutcome] = []
    path = [(0.0, 0.0, 0.0), (10.0, 200.0, 3.7)]
    plan_id = router.request(STRATEGY, 1, now=2.0, path=path, params="to:1", on_outcome=outcomes.append,
                             timeout_s=1.0)
    sent = outbox.requests[0]
    assert sent.plan_id == plan_id and len(plan_id) == 36 and router.is_broadcast_message(sent)
    assert sent.geometry.start_time_s == pytest.approx(2.0)
    assert sent.geometry.start_ecef_m[0] == pytest.approx(40.0)  # downtrack 40 m at t = 2 s
    assert 1 + len(sent.geometry.offsets_m) == 60
    router.tick(3.0)
    assert outcomes[0].accepted  # broadcast, nobody objected


@pytest.mark.parametrize("urgency", [-1, 1001, 1.5], ids=["negative", "too-big", "not-int"])
def test_request_rejects_bad_urgency(router: MobilityRouter, urgency) -> None:
    with pytest.raises(MobilityRouterError):
        router.request(STRATEGY, 1, now=0.0, params="to:1", urgency=urgency)


@pytest.mark.parametrize(
    ("answers", "expected"),
    [((MobilityAnswer.ACK, MobilityAnswer.NACK), MobilityAnswer.NACK),
     ((MobilityAnswer.NO_RESPONSE, MobilityAnswer.ACK), MobilityAnswer.ACK),
     ((MobilityAnswer.NO_RESPONSE, MobilityAnswer.NO_RESPONSE), MobilityAnswer.NO_RESPONSE)],
    ids=["nack-wins", "ack-over-silence", "all-silent"],
)
def test_several_handlers_combine(router: MobilityRouter, answers, expected) -> None:
    for answer in answers:
        router.register_request_handler(STRATEGY, lambda r, c, a=answer: a)
    assert router.handle_request(Msg(OTHER, HOST), now=0.0).answer is expected


def test_request_is_checked_against_host_plan_first(router: MobilityRouter, outbox: Outbox) -> None:
    router.set_host_plan(straight(0.0, 0.0, 20.0, 0.0), now=0.0)
    got = []

    def handler(request, conflicts):
        got.append(conflicts)
        return RequestDecision.nack() if conflicts else RequestDecision.ack()

    router.register_request_handler(STRATEGY, handler)
    # The other vehicle cuts into the host's lane 5 m ahead, at the host's speed.
    router.handle_request(Msg(OTHER, "", "cut", geometry=geometry_of(straight(0.0, 5.0, 20.0, 0.0))), now=0.0)
    # Another stays in its own lane.
    router.handle_request(Msg(OTHER, "", "stay", geometry=geometry_of(straight(0.0, 10.0, 20.0, 3.7))), now=0.0)
    assert [len(c) > 0 for c in got] == [True, False]
    assert [r.accepted for r in outbox.responses] == [False, True]
    assert outbox.responses[0].decision.reason is ResponseReason.PLAN_CONFLICT


def test_accepted_request_path_is_stored_for_the_conflict_handler(outbox: Outbox) -> None:
    notified = []
    detector = ConflictDetector(handler=notified.append)
    router = MobilityRouter(MobilityRouterConfig(host_static_id=HOST), outbox.make(), FakeMessages(),
                            detector, to_route_space=to_route_space, to_ecef=to_ecef)
    router.set_host_plan(straight(0.0, 0.0, 20.0, 0.0), now=0.0)
    router.register_request_handler(STRATEGY, lambda r, c: RequestDecision.ack())
    router.handle_request(Msg(OTHER, HOST, "cut", geometry=geometry_of(straight(0.0, 5.0, 20.0, 0.0))), now=0.0)
    assert len(notified) == 1 and notified[0][0].vehicle_ids == (OTHER,)


def test_nacked_request_path_is_not_stored(router: MobilityRouter) -> None:
    router.set_host_plan(straight(0.0, 0.0, 20.0, 0.0), now=0.0)
    router.register_request_handler(STRATEGY, lambda r, c: RequestDecision.nack())
    router.handle_request(Msg(OTHER, HOST, "cut", geometry=geometry_of(straight(0.0, 5.0, 20.0, 0.0))), now=0.0)
    assert router.conflict_detector.stored_vehicle_ids(now=0.0) == []


def test_failing_handler_is_isolated_when_an_error_callback_is_given(outbox: Outbox) -> None:
    errors = []
    router = MobilityRouter(MobilityRouterConfig(host_static_id=HOST), outbox.make(), FakeMessages(),
                            on_handler_error=lambda strategy, exc: errors.append((strategy, str(exc))))

    def broken(request, conflicts):
        raise RuntimeError("boom")

    router.register_request_handler(STRATEGY, broken)
    router.register_request_handler(STRATEGY, lambda r, c: RequestDecision.nack())
    assert router.handle_request(Msg(OTHER, HOST), now=0.0).answer is MobilityAnswer.NACK
    assert errors == [(STRATEGY, "boom")] and router.stats.handler_errors == 1


def test_failing_handler_propagates_without_error_callback(router: MobilityRouter) -> None:
    def broken(request, conflicts):
        raise RuntimeError("boom")

    router.register_request_handler(STRATEGY, broken)
    with pytest.raises(RuntimeError):
        router.handle_request(Msg(OTHER, HOST), now=0.0)


def test_bad_handler_return_is_an_error(router: MobilityRouter) -> None:
    router.register_request_handler(STRATEGY, lambda r, c: "yes")
    with pytest.raises(MobilityRouterError):
        router.handle_request(Msg(OTHER, HOST), now=0.0)


# -- outgoing requests: broadcast and unicast semantics ------------------------------
def _send(router: MobilityRouter, recipient: str, outcomes: list[RequestOutcome]) -> str:
    return router.send_request(Msg(HOST, recipient, "mine"), now=0.0, on_outcome=outcomes.append, timeout_s=1.0)


@pytest.mark.parametrize(
    ("recipient", "accepted"),
    [("", True), (OTHER, False)],
    ids=["broadcast-silence-means-yes", "unicast-silence-means-no"],
)
def test_no_answer_semantics(router: MobilityRouter, recipient: str, accepted: bool) -> None:
    outcomes: list[RequestOutcome] = []
    _send(router, recipient, outcomes)
    router.tick(0.99)
    assert outcomes == []
    router.tick(1.0)
    assert len(outcomes) == 1 and outcomes[0].accepted is accepted and outcomes[0].timed_out


@pytest.mark.parametrize(
    ("recipient", "answer_accepted", "resolved_at_once", "accepted"),
    [(OTHER, True, True, True), (OTHER, False, True, False), ("", False, True, False), ("", True, False, True)],
    ids=["unicast-ack", "unicast-nack", "broadcast-nack", "broadcast-ack-waits"],
)
def test_answers_resolve_requests(router: MobilityRouter, recipient, answer_accepted, resolved_at_once,
                                  accepted) -> None:
    outcomes: list[RequestOutcome] = []
    _send(router, recipient, outcomes)
    router.handle_response(Msg(OTHER, HOST, "mine", accepted=answer_accepted), now=0.2)
    assert len(outcomes) == (1 if resolved_at_once else 0)
    router.tick(2.0)
    assert len(outcomes) == 1 and outcomes[0].accepted is accepted


def test_nack_is_reported_with_its_sender(router: MobilityRouter) -> None:
    outcomes: list[RequestOutcome] = []
    _send(router, "", outcomes)
    router.handle_response(Msg("THIRD-3", HOST, "mine", accepted=True), now=0.1)
    router.handle_response(Msg(OTHER, HOST, "mine", accepted=False), now=0.2)
    assert outcomes[0].nacked_by == (OTHER,) and outcomes[0].acked_by == ("THIRD-3",)


def test_response_for_another_host_is_ignored(router: MobilityRouter) -> None:
    outcomes: list[RequestOutcome] = []
    _send(router, OTHER, outcomes)
    router.handle_response(Msg(OTHER, "NOT-ME", "mine", accepted=False), now=0.1)
    router.tick(1.0)
    assert outcomes[0].timed_out and outcomes[0].nacked_by == ()


def test_response_handlers_see_responses_to_their_strategy(router: MobilityRouter) -> None:
    seen = []
    router.register_response_handler(STRATEGY, seen.append)
    _send(router, OTHER, [])
    router.handle_response(Msg(OTHER, HOST, "mine", accepted=True), now=0.1)
    assert len(seen) == 1


def test_request_is_published(router: MobilityRouter, outbox: Outbox) -> None:
    _send(router, "", [])
    assert [m.plan_id for m in outbox.requests] == ["mine"]


def test_duplicate_pending_plan_is_rejected(router: MobilityRouter) -> None:
    _send(router, "", [])
    with pytest.raises(MobilityRouterError):
        _send(router, "", [])


def test_cancelled_request_never_calls_back(router: MobilityRouter) -> None:
    outcomes: list[RequestOutcome] = []
    _send(router, "", outcomes)
    assert router.cancel_request("mine") is True
    router.tick(5.0)
    assert outcomes == []


# -- host path publication -----------------------------------------------------------
def test_host_path_published_on_change(router: MobilityRouter, outbox: Outbox) -> None:
    router.set_host_plan(straight(0.0, 0.0, 20.0, 0.0, n=100), now=0.0)
    assert len(outbox.paths) == 1
    router.set_host_plan(straight(0.0, 0.0, 20.0, 0.0, n=100), now=0.5)  # same plan: no change
    assert len(outbox.paths) == 1
    router.set_host_plan(straight(0.5, 10.0, 15.0, 0.0, n=100), now=0.5)
    assert len(outbox.paths) == 2


def test_host_path_republished_every_3_s(router: MobilityRouter, outbox: Outbox) -> None:
    router.set_host_plan(straight(0.0, 0.0, 20.0, 0.0, n=200), now=0.0)
    times = []
    for k in range(1, 101):
        now = 0.1 * k
        before = len(outbox.paths)
        router.tick(now)
        if len(outbox.paths) > before:
            times.append(round(now, 6))
    assert times == [3.0, 6.0, 9.0]


def test_host_path_has_at_most_60_points_0_1_s_apart(router: MobilityRouter, outbox: Outbox) -> None:
    router.set_host_plan(straight(0.0, 0.0, 20.0, 0.0, n=300), now=1.0)
    geometry = outbox.paths[0].geometry
    assert 1 + len(geometry.offsets_m) == 60
    assert geometry.start_time_s == pytest.approx(1.0)
    assert geometry.start_ecef_m[0] == pytest.approx(20.0)  # where the plan is at now=1.0
    np.testing.assert_allclose(geometry.offsets_m[:, 0], 2.0)  # 20 m/s x 0.1 s


def test_host_path_shortens_near_plan_end(router: MobilityRouter, outbox: Outbox) -> None:
    router.set_host_plan(straight(0.0, 0.0, 20.0, 0.0, n=31), now=0.0)  # plan ends at 3.0 s
    router.tick(2.0)  # not due
    router.tick(3.0)  # due, one point left
    assert [1 + len(p.geometry.offsets_m) for p in outbox.paths] == [31, 1]


def test_no_host_path_after_plan_end(router: MobilityRouter, outbox: Outbox) -> None:
    router.set_host_plan(straight(0.0, 0.0, 20.0, 0.0, n=10), now=0.0)
    router.tick(3.0)
    assert len(outbox.paths) == 1


def test_incoming_path_reaches_detector_and_handlers(router: MobilityRouter) -> None:
    seen = []
    router.register_path_handler(seen.append)
    router.set_host_plan(straight(0.0, 0.0, 20.0, 0.0), now=0.0)
    conflicts = router.handle_path(Msg(OTHER, "", geometry=geometry_of(straight(0.0, 40.0, 10.0, 0.0))), now=0.0)
    assert len(seen) == 1 and conflicts and conflicts[0].vehicle_ids == (OTHER,)


def test_sample_host_path_interpolates() -> None:
    plan = RoutePath.from_points([(0.0, 0.0, 0.0), (1.0, 10.0, 1.0)])
    sampled = sample_host_path(plan, now=0.25)
    assert len(sampled) == 8  # 0.25, 0.35, ... 0.95
    assert sampled.downtrack_m[0] == pytest.approx(2.5)


@pytest.mark.parametrize(
    "kwargs",
    [{"host_static_id": ""}, {"host_static_id": "UNSET"}, {"host_static_id": "A1", "path_max_points": 0},
     {"host_static_id": "A1", "request_timeout_s": 0.0}],
    ids=["empty-id", "broadcast-id", "zero-points", "zero-timeout"],
)
def test_bad_config_is_rejected(kwargs) -> None:
    with pytest.raises(MobilityRouterError):
        MobilityRouterConfig(**kwargs)


def test_bad_strategy_is_rejected(router: MobilityRouter) -> None:
    with pytest.raises(MobilityRouterError):
        router.register_request_handler("x", lambda r, c: None)
