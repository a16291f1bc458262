"""The bridge on a simulated context, without a socket: every operation, roles, throttling,
refusals that change nothing."""

from __future__ import annotations

import json

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from carma import msgs
from carma.core import Context, Node
from carma.msgs import carma_msgs
from carma.ui.auth import Authenticator, Role
from carma.ui.bridge import Bridge

TOKEN = "test-operator-token-0123"


class Link:
    """A client as the bridge sees it: frames land in a list."""

    def __init__(self, level: str = "info") -> None:
        self.peer = "test"
        self.status_level = level
        self.frames: list[dict] = []

    def send(self, text: str) -> None:
        self.frames.append(json.loads(text))

    def ops(self, op: str) -> list[dict]:
        return [f for f in self.frames if f["op"] == op]

    def errors(self) -> list[str]:
        return [f["msg"] for f in self.frames if f["op"] == "status" and f["level"] == "error"]


class Vehicle(Node):
    """Publishes guidance state at 10 Hz; serves engage (a command) and get_plugins (read-only)."""

    def on_configure(self) -> None:
        self.engaged = False
        self.commands: list = []
        self.pub = self.create_publisher(carma_msgs.GuidanceState, "/veh1/guidance/state")
        self.create_subscription(carma_msgs.OperatorSpeedLimit, "/veh1/ui/speed_limit", self.commands.append)
        self.create_timer(0.1, self.tick)
        self.create_service(carma_msgs.SetGuidanceEngaged, "/veh1/guidance/engage", self.engage)
        self.create_service(carma_msgs.GetPlugins, "/veh1/guidance/get_plugins",
                            lambda r: carma_msgs.GetPlugins.Response(
                                plugins=[carma_msgs.PluginInfo(name="Cruising", activated=True)]))
        self.count = 0

    def tick(self) -> None:
        self.count += 1
        self.pub.publish(carma_msgs.GuidanceState(state=3 if self.engaged else 1, state_name=str(self.count)))

    def engage(self, request):
        self.engaged = bool(request.engage)
        return carma_msgs.SetGuidanceEngaged.Response(success=True, message="ok")


@pytest.fixture
def setup():
    ctx = Context.simulated(seed=1)
    vehicle = ctx.add_node(Vehicle, "guidance", "/veh1/guidance")
    bridge = Bridge(ctx, Authenticator(TOKEN))
    yield ctx, vehicle, bridge
    ctx.shutdown()


def connect(bridge, level="info") -> Link:
    link = Link(level)
    bridge.connect(link)
    return link


def test_subscribe_receives_the_json_form(setup):
    ctx, vehicle, bridge = setup
    link = connect(bridge)
    bridge.handle(link, {"op": "subscribe", "topic": "/veh1/guidance/state", "id": "s1"})
    ctx.spin_for(0.55)
    published = link.ops("publish")
    assert len(published) == 5
    assert published[0]["topic"] == "/veh1/guidance/state"
    # the message is the platform's JSON form, field for field
    assert msgs.from_dict("carma_msgs/msg/GuidanceState", published[-1]["msg"]).state_name == "5"
    bridge.handle(link, {"op": "unsubscribe", "topic": "/veh1/guidance/state", "id": "s1"})
    ctx.spin_for(0.5)
    assert len(link.ops("publish")) == 5
    assert "/veh1/guidance/state" in ctx.graph.topics  # the platform's own endpoints stay
    assert bridge.node.fqn not in ctx.graph.topics["/veh1/guidance/state"].subscribers


def test_throttle_rate_and_queue_length(setup):
    ctx, vehicle, bridge = setup
    slow, fast = connect(bridge), connect(bridge)
    bridge.handle(slow, {"op": "subscribe", "topic": "/veh1/guidance/state", "throttle_rate": 500})
    bridge.handle(fast, {"op": "subscribe", "topic": "veh1/guidance/state"})  # leading slash optional
    ctx.spin_for(2.05)
    assert len(fast.ops("publish")) == 20
    got = [int(f["msg"]["state_name"]) for f in slow.ops("publish")]
    # one every 0.5 s (0.1, 0.6, 1.1, 1.6 s), each the newest message when the window opened
    # (queue_length 0 -> a buffer of 1): the one of 0.5 s, 1.0 s, 1.5 s
    assert got == [1, 5, 10, 15]
    # one bridge subscription feeds both clients
    assert ctx.graph.topics["/veh1/guidance/state"].subscribers.count(bridge.node.fqn) == 1


def test_queue_length_keeps_a_backlog_in_order(setup):
    ctx, vehicle, bridge = setup
    link = connect(bridge)
    bridge.handle(link, {"op": "subscribe", "topic": "/veh1/guidance/state", "throttle_rate": 300,
                         "queue_length": 3})
    ctx.spin_for(1.05)
    got = [int(f["msg"]["state_name"]) for f in link.ops("publish")]
    assert got == sorted(got) and got[0] == 1 and len(got) == 4


def test_unknown_topic_bad_type_and_fields_are_status_errors(setup):
    ctx, vehicle, bridge = setup
    link = connect(bridge)
    before = set(ctx.graph.topics)
    bridge.handle(link, {"op": "subscribe", "topic": "/nope", "id": 7})
    bridge.handle(link, {"op": "subscribe", "topic": "/veh1/guidance/state", "type": "carma_msgs/HostState"})
    bridge.handle(link, {"op": "subscribe", "topic": "/other", "type": "carma_msgs/NoSuchType"})
    bridge.handle(link, {"op": "subscribe", "topic": "/veh1/guidance/state", "throttle_rate": -1})
    bridge.handle(link, {"op": "fly"})
    bridge.handle(link, {"topic": "/x"})
    errors = link.errors()
    assert len(errors) == 6
    assert "/nope" in errors[0] and "no 'type'" in errors[0]
    assert link.ops("status")[0]["id"] == 7
    assert "carma_msgs/msg/GuidanceState" in errors[1]
    assert "NoSuchType" in errors[2]
    assert "throttle_rate" in errors[3]
    assert "unknown op 'fly'" in errors[4]
    assert "no 'op'" in errors[5]
    assert set(ctx.graph.topics) == before


def test_observer_cannot_command_and_nothing_changes(setup):
    ctx, vehicle, bridge = setup
    link = connect(bridge)
    bridge.handle(link, {"op": "call_service", "service": "/veh1/guidance/engage", "args": {"engage": True},
                         "id": "c1"})
    bridge.handle(link, {"op": "publish", "topic": "/veh1/ui/speed_limit", "msg": {"active": True}})
    bridge.handle(link, {"op": "advertise", "topic": "/veh1/ui/speed_limit", "type": "carma_msgs/OperatorSpeedLimit"})
    ctx.spin_for(0.5)
    assert vehicle.engaged is False and vehicle.commands == []
    errors = link.errors()
    assert len(errors) == 3 and all("refused" in e and "auth" in e for e in errors)
    # the refused call is also answered as a failed call, so a waiting client is not left hanging
    (response,) = link.ops("service_response")
    assert response["id"] == "c1" and response["result"] is False and "refused" in response["values"]
    assert bridge.stats.refused == 3
    assert bridge.node.fqn not in ctx.graph.topics["/veh1/ui/speed_limit"].publishers


def test_observer_calls_read_only_services(setup):
    ctx, vehicle, bridge = setup
    link = connect(bridge)
    bridge.handle(link, {"op": "call_service", "service": "/veh1/guidance/get_plugins", "id": 1})
    ctx.spin_for(0.1)
    (response,) = link.ops("service_response")
    assert response["result"] is True and response["values"]["plugins"][0]["name"] == "Cruising"


def test_operator_after_auth_engages_and_publishes(setup):
    ctx, vehicle, bridge = setup
    link = connect(bridge)
    bridge.handle(link, {"op": "auth", "mac": "wrong", "client": "", "dest": "", "rand": "", "t": 0,
                         "level": "operator", "end": 0})
    assert bridge.role_of(link) is Role.OBSERVER and "auth refused" in link.errors()[0]
    bridge.handle(link, {"op": "auth", "mac": TOKEN, "client": "", "dest": "", "rand": "", "t": 0,
                         "level": "operator", "end": 0})
    assert bridge.role_of(link) is Role.OPERATOR
    bridge.handle(link, {"op": "call_service", "service": "/veh1/guidance/engage", "args": [True], "id": 2})
    bridge.handle(link, {"op": "publish", "topic": "/veh1/ui/speed_limit",
                         "msg": {"active": True, "speed_mps": 12.5}})
    ctx.spin_for(0.2)
    assert vehicle.engaged is True
    assert len(vehicle.commands) == 1 and vehicle.commands[0].speed_mps == 12.5
    (response,) = link.ops("service_response")
    assert response == {"op": "service_response", "service": "/veh1/guidance/engage", "id": 2,
                        "values": {"success": True, "message": "ok"}, "result": True}


def test_rosauth_mac(setup):
    ctx, vehicle, bridge = setup
    now = 1_800_000_000.0
    bridge.auth._wall = lambda: now
    link = connect(bridge)
    mac = Authenticator.rosauth_mac(TOKEN, "c", "d", "r", now, "operator", now + 60)
    stale = Authenticator.rosauth_mac(TOKEN, "c", "d", "r", now - 60, "operator", now + 60)
    bridge.handle(link, {"op": "auth", "mac": stale, "client": "c", "dest": "d", "rand": "r", "t": now - 60,
                         "level": "operator", "end": now + 60})
    assert bridge.role_of(link) is Role.OBSERVER and "server clock" in link.errors()[0]
    bridge.handle(link, {"op": "auth", "mac": mac, "client": "c", "dest": "d", "rand": "r", "t": now,
                         "level": "operator", "end": now + 60})
    assert bridge.role_of(link) is Role.OPERATOR


def test_operator_bad_message_fields_change_nothing(setup):
    ctx, vehicle, bridge = setup
    link = connect(bridge)
    bridge.handle(link, {"op": "auth", "mac": TOKEN, "client": "", "dest": "", "rand": "", "t": 0,
                         "level": "operator", "end": 0})
    publishers = list(ctx.graph.topics["/veh1/ui/speed_limit"].publishers)
    bridge.handle(link, {"op": "publish", "topic": "/veh1/ui/speed_limit", "msg": {"speed_mps": "fast"}})
    bridge.handle(link, {"op": "publish", "topic": "/veh1/ui/speed_limit", "msg": {"colour": 1}})
    bridge.handle(link, {"op": "call_service", "service": "/veh1/guidance/engage", "args": {"engage": 1}})
    bridge.handle(link, {"op": "call_service", "service": "/veh1/guidance/nothing"})
    ctx.spin_for(0.2)
    errors = link.errors()
    assert len(errors) == 4
    assert "msg.speed_mps" in errors[0] and "expected a number" in errors[0]
    assert "msg: unknown field 'colour'" in errors[1]
    assert "args.engage" in errors[2] and "/veh1/guidance/engage" in errors[2]
    assert "no service /veh1/guidance/nothing" in errors[3]
    assert vehicle.commands == [] and vehicle.engaged is False
    assert ctx.graph.topics["/veh1/ui/speed_limit"].publishers == publishers


def test_rosapi_from_the_graph(setup):
    ctx, vehicle, bridge = setup
    link = connect(bridge)
    for service, args in (("/rosapi/topics", {}), ("/rosapi/topic_type", {"topic": "/veh1/guidance/state"}),
                          ("/rosapi/services", {}), ("/rosapi/service_type", {"service": "/veh1/guidance/engage"}),
                          ("/rosapi/nodes", {}), ("/rosapi/node_details", {"node": "/veh1/guidance/guidance"}),
                          ("/rosapi/topics_for_type", {"type": "carma_msgs/GuidanceState"}),
                          ("/rosapi/topics_and_raw_types", {}), ("/rosapi/get_time", {})):
        bridge.handle(link, {"op": "call_service", "service": service, "args": args, "id": service})
    answers = {f["id"]: f["values"] for f in link.ops("service_response")}
    topics = answers["/rosapi/topics"]
    assert "/veh1/guidance/state" in topics["topics"]
    assert topics["types"][topics["topics"].index("/veh1/guidance/state")] == "carma_msgs/msg/GuidanceState"
    assert answers["/rosapi/topic_type"] == {"type": "carma_msgs/msg/GuidanceState"}
    assert {"/veh1/guidance/engage", "/rosapi/topics"} <= set(answers["/rosapi/services"]["services"])
    assert answers["/rosapi/service_type"] == {"type": "carma_msgs/srv/SetGuidanceEngaged"}
    assert {"/veh1/guidance/guidance", "/ui/rosbridge"} <= set(answers["/rosapi/nodes"]["nodes"])
    assert "/veh1/guidance/state" in answers["/rosapi/node_details"]["publishing"]
    assert answers["/rosapi/topics_for_type"] == {"topics": ["/veh1/guidance/state"]}
    raw = answers["/rosapi/topics_and_raw_types"]
    text = raw["typedefs_full_text"][raw["topics"].index("/veh1/guidance/state")]
    assert text.startswith("uint8 STARTUP=0") and "MSG: std_msgs/Header" in text
    assert answers["/rosapi/get_time"]["time"]["sec"] == int(ctx.now())
    bridge.handle(link, {"op": "call_service", "service": "/rosapi/topic_type", "args": {"topik": "/x"}})
    assert "topik" in link.errors()[-1]


def test_disconnect_releases_everything(setup):
    ctx, vehicle, bridge = setup
    link = connect(bridge)
    bridge.handle(link, {"op": "auth", "mac": TOKEN, "client": "", "dest": "", "rand": "", "t": 0,
                         "level": "operator", "end": 0})
    bridge.handle(link, {"op": "subscribe", "topic": "/veh1/guidance/state"})
    bridge.handle(link, {"op": "advertise", "topic": "/ui/test_topic", "type": "std_msgs/String"})
    assert "/ui/test_topic" in ctx.graph.topics
    bridge.disconnect(link)
    ctx.spin_for(0.3)
    assert link.ops("publish") == []
    assert "/ui/test_topic" not in ctx.graph.topics
    assert bridge.node.fqn not in ctx.graph.topics["/veh1/guidance/state"].subscribers
    assert bridge.stats.clients_connected == 0


def test_status_level_filters(setup):
    ctx, vehicle, bridge = setup
    link = connect(bridge, level="error")
    bridge.handle(link, {"op": "auth", "mac": TOKEN, "client": "", "dest": "", "rand": "", "t": 0,
                         "level": "operator", "end": 0})
    assert link.frames == []  # the info status is below the client's level
    bridge.handle(link, {"op": "set_level", "level": "none"})
    bridge.handle(link, {"op": "subscribe", "topic": "/nope"})
    assert link.frames == []
    bridge.handle(link, {"op": "set_level", "level": "loud"})  # itself an error, but level is none
    assert link.status_level == "none"


def test_a_throttled_stream_converts_only_what_it_sends(setup, monkeypatch):
    ctx, vehicle, bridge = setup
    calls = []
    real = msgs.to_dict
    monkeypatch.setattr(msgs, "to_dict", lambda m: calls.append(m) or real(m))
    a, b = connect(bridge), connect(bridge)
    for link in (a, b):
        bridge.handle(link, {"op": "subscribe", "topic": "/veh1/guidance/state", "throttle_rate": 500})
    ctx.spin_for(2.05)
    assert len(a.ops("publish")) == len(b.ops("publish")) == 4
    converted = [m for m in calls if isinstance(m, carma_msgs.GuidanceState)]  # to_dict recurses into fields
    assert len(converted) == 4  # 20 messages came, 4 were sent, each converted once for both clients


class Instructor(Node):
    """An event topic (operator instructions) at 10 Hz beside the periodic guidance state."""

    def on_configure(self) -> None:
        pub = self.create_publisher(carma_msgs.UiInstruction, "/veh1/ui/instructions")
        self.create_timer(0.1, lambda: pub.publish(carma_msgs.UiInstruction(msg="take over")))


def test_over_its_budget_the_bridge_sheds_periodic_messages_never_events():
    ctx = Context.simulated(seed=1)
    try:
        ctx.add_node(Vehicle, "guidance", "/veh1/guidance")
        ctx.add_node(Instructor, "instructor", "/veh1/test")
        bridge = Bridge(ctx, Authenticator(TOKEN), max_busy_fraction=1e-9)  # any work is over budget
        link = connect(bridge)
        for topic in ("/veh1/guidance/state", "/veh1/ui/instructions"):
            bridge.handle(link, {"op": "subscribe", "topic": topic})
        ctx.spin_for(1.05)
        got = [f["topic"] for f in link.ops("publish")]
        assert got.count("/veh1/ui/instructions") == 10
        assert got.count("/veh1/guidance/state") < 10 and bridge.stats.shed > 0
        assert got.count("/veh1/guidance/state") + bridge.stats.shed == 10
    finally:
        ctx.shutdown()


def test_limits_per_client_and_bad_options():
    from carma.core.errors import ConfigError

    ctx = Context.simulated(seed=1)
    try:
        ctx.add_node(Vehicle, "guidance", "/veh1/guidance")
        bridge = Bridge(ctx, Authenticator(TOKEN), max_topics_per_client=2)
        link = connect(bridge)
        for k in range(3):
            bridge.handle(link, {"op": "subscribe", "topic": f"/ui/test/t{k}", "type": "std_msgs/String"})
        assert len(link.errors()) == 1 and "limit 2" in link.errors()[0]
        assert "/ui/test/t2" not in ctx.graph.topics
        with pytest.raises(ConfigError, match="ui max_busy_fraction: must be in"):
            Bridge(ctx, Authenticator(TOKEN), name="other", max_busy_fraction=0)
    finally:
        ctx.shutdown()


_json = st.recursive(st.none() | st.booleans() | st.integers(-2**40, 2**40) | st.floats(allow_nan=False)
                     | st.text(max_size=12), lambda inner: st.lists(inner, max_size=3)
                     | st.dictionaries(st.text(max_size=8), inner, max_size=3), max_leaves=8)
_ops = st.sampled_from(["subscribe", "unsubscribe", "advertise", "unadvertise", "publish", "call_service",
                        "service_response", "auth", "set_level", "advertise_service", "nonsense"])
_keys = st.sampled_from(["topic", "type", "msg", "args", "service", "throttle_rate", "queue_length", "id",
                         "compression", "fragment_size", "timeout", "level", "mac", "t", "end", "values"])
_values = _json | st.sampled_from(["/veh1/guidance/state", "/veh1/guidance/engage", "/veh1/ui/speed_limit",
                                   "carma_msgs/GuidanceState", "carma_msgs/OperatorSpeedLimit", TOKEN,
                                   "/rosapi/topics", "std_msgs/String", {"speed_mps": 3.0}, {"engage": True}])


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(frames=st.lists(st.builds(lambda op, extra: {"op": op, **extra}, _ops,
                                 st.dictionaries(_keys, _values, max_size=5)), min_size=1, max_size=6))
def test_no_frame_raises_into_the_executor(setup, frames):
    """Random operations: the bridge answers or ignores each one, never raises, and an
    observer's frames never engage or publish."""
    ctx, vehicle, bridge = setup
    link = connect(bridge)
    before = len(ctx.callback_errors)
    for frame in frames:
        frame = {k: v for k, v in frame.items() if not (k == "mac" and v == TOKEN)}  # stays an observer
        bridge.handle(link, frame)
    ctx.spin_for(0.05)
    bridge.disconnect(link)
    assert len(ctx.callback_errors) == before
    assert vehicle.engaged is False and vehicle.commands == []
    assert not [f for f in link.frames if f["op"] == "status" and "internal error" in f["msg"]]


@settings(max_examples=200, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(frames=st.lists(st.builds(lambda op, extra: {"op": op, **extra}, _ops,
                                 st.dictionaries(_keys, _values, max_size=5)), min_size=1, max_size=6))
def test_no_operator_frame_raises_into_the_executor(setup, frames):
    ctx, vehicle, bridge = setup
    link = connect(bridge)
    bridge.handle(link, {"op": "auth", "mac": TOKEN, "client": "", "dest": "", "rand": "", "t": 0,
                         "level": "operator", "end": 0})
    before = len(ctx.callback_errors)
    for frame in frames:
        bridge.handle(link, frame)
    ctx.spin_for(0.05)
    bridge.disconnect(link)
    assert len(ctx.callback_errors) == before
    assert not [f for f in link.frames if f["op"] == "status" and "internal error" in f["msg"]]
