"""Lifecycle, namespaces, services and timeouts, graph registry, log topic."""

import pytest

from carma.core import Context, Node
from carma.core.errors import LifecycleError, ServiceError, ServiceTimeout
from carma.core.names import NameError, resolve
from carma.msgs import carma_msgs


class Recording(Node):
    def on_configure(self):
        self.events = getattr(self, "events", []) + ["configure"]
        self.heard = []
        self.ticks = 0
        self.create_subscription(carma_msgs.SpeedAccel, "cmd", self.heard.append)
        self.pub = self.create_publisher(carma_msgs.SpeedAccel, "cmd")
        self.create_timer(0.1, self.tick)

    def tick(self):
        self.ticks += 1

    def on_activate(self):
        self.events.append("activate")

    def on_deactivate(self):
        self.events.append("deactivate")

    def on_cleanup(self):
        self.events.append("cleanup")

    def on_shutdown(self):
        self.events.append("shutdown")


def test_add_node_configures_and_activates(sim_ctx):
    node = sim_ctx.add_node(Recording, "n")
    assert node.state == "active"
    assert node.events == ["configure", "activate"]


def test_full_lifecycle_round_trip(sim_ctx):
    node = sim_ctx.add_node(Recording, "n", activate=False)
    assert node.state == "inactive"
    assert node.activate() and node.state == "active"
    assert node.deactivate() and node.state == "inactive"
    assert node.cleanup() and node.state == "unconfigured"
    assert node.configure() and node.state == "inactive"
    node.shutdown()
    assert node.state == "finalized"
    assert node.events == ["configure", "activate", "deactivate", "cleanup", "configure", "shutdown"]


def test_double_shutdown_is_harmless(sim_ctx):
    node = sim_ctx.add_node(Recording, "n")
    node.shutdown()
    node.shutdown()
    assert node.state == "finalized"
    assert node.events.count("shutdown") == 1
    assert node.events.count("deactivate") == 1
    assert "/n" not in sim_ctx.graph.nodes


@pytest.mark.parametrize("state_setup, transition", [
    ("active", "activate"), ("active", "configure"), ("active", "cleanup"),
    ("inactive", "configure"), ("inactive", "deactivate"),
    ("unconfigured", "activate"), ("unconfigured", "deactivate"), ("unconfigured", "cleanup"),
])
def test_illegal_transitions_raise(sim_ctx, state_setup, transition):
    node = sim_ctx.add_node(Recording, "n", activate=(state_setup == "active"))
    if state_setup == "unconfigured":
        node.cleanup()
    assert node.state == state_setup
    with pytest.raises(LifecycleError, match=f"cannot {transition} from state {state_setup}"):
        getattr(node, transition)()


def test_transitions_after_shutdown_raise(sim_ctx):
    node = sim_ctx.add_node(Recording, "n")
    node.shutdown()
    with pytest.raises(LifecycleError):
        node.configure()


def test_inactive_node_neither_hears_nor_ticks_nor_publishes(sim_ctx):
    node = sim_ctx.add_node(Recording, "n")
    other = sim_ctx.add_node(Recording, "o")
    node.deactivate()
    other.pub.publish(carma_msgs.SpeedAccel(speed_mps=1.0))
    node.pub.publish(carma_msgs.SpeedAccel(speed_mps=2.0))
    sim_ctx.spin_for(1.0)
    assert node.heard == [] and node.ticks == 0
    assert [m.speed_mps for m in other.heard] == [1.0]
    node.activate()
    sim_ctx.spin_for(1.0)
    assert node.ticks == 10


def test_failing_configure_is_reported_not_raised(sim_ctx):
    class Broken(Node):
        def on_configure(self):
            raise RuntimeError("no device")

    node = sim_ctx.add_node(Broken, "broken")
    assert node.state == "unconfigured"
    assert sim_ctx.failures == [("/broken", "configure", "RuntimeError: no device")]


def test_two_vehicles_side_by_side_are_namespaced(sim_ctx):
    a = sim_ctx.add_node(Recording, "guidance", "/veh1/guidance")
    b = sim_ctx.add_node(Recording, "guidance", "/veh2/guidance")
    a.pub.publish(carma_msgs.SpeedAccel(speed_mps=1.0))
    sim_ctx.spin_for(0.0)
    assert [m.speed_mps for m in a.heard] == [1.0]
    assert b.heard == []
    assert set(sim_ctx.graph.topics) == {"/veh1/guidance/cmd", "/veh2/guidance/cmd"}
    assert set(sim_ctx.graph.nodes) == {"/veh1/guidance/guidance", "/veh2/guidance/guidance"}


def test_duplicate_node_name_is_rejected(sim_ctx):
    sim_ctx.add_node(Recording, "n", "/veh1")
    with pytest.raises(NameError, match="already exists"):
        sim_ctx.add_node(Recording, "n", "/veh1")


@pytest.mark.parametrize("name, expected", [
    ("cmd", "/veh1/guidance/cmd"),
    ("/abs/topic", "/abs/topic"),
    ("~/state", "/veh1/guidance/arbitrator/state"),
    ("sub/topic", "/veh1/guidance/sub/topic"),
])
def test_name_resolution(name, expected):
    assert resolve(name, "/veh1/guidance", "arbitrator") == expected


@pytest.mark.parametrize("bad", ["1abc", "a b", "a//b", "-x", ""])
def test_bad_names_are_rejected(bad):
    with pytest.raises(NameError):
        resolve(bad, "/veh1", "node")


def test_graph_knows_types_publishers_and_subscribers(sim_ctx):
    sim_ctx.add_node(Recording, "n", "/veh1")
    topic = sim_ctx.graph.topics["/veh1/cmd"]
    assert topic.type == "carma_msgs/msg/SpeedAccel"
    assert topic.publishers == ["/veh1/n"] and topic.subscribers == ["/veh1/n"]


class Server(Node):
    def on_configure(self):
        self.create_service(carma_msgs.GetStatus, "~/get_status", self.handle)
        self.create_service(carma_msgs.GetDriverApi, "~/slow", self.slow)
        self.create_service(carma_msgs.SetEnableRobotic, "~/broken", self.broken)

    def handle(self, request):
        return carma_msgs.GetStatus.Response(status=carma_msgs.DriverStatus(name=self.fqn, status=1))

    def slow(self, request):
        return "not a response"

    def broken(self, request):
        raise ValueError("bad state")


class Caller(Node):
    def on_configure(self):
        self.status = self.create_client(carma_msgs.GetStatus, "/veh1/server/get_status")
        self.missing = self.create_client(carma_msgs.GetStatus, "/veh1/nobody/get_status")
        self.wrong = self.create_client(carma_msgs.GetDriverApi, "/veh1/server/slow")
        self.broken = self.create_client(carma_msgs.SetEnableRobotic, "/veh1/server/broken")


def test_service_call_returns_the_response(sim_ctx):
    sim_ctx.add_node(Server, "server", "/veh1")
    caller = sim_ctx.add_node(Caller, "caller", "/veh1")
    future = caller.status.call_async(carma_msgs.GetStatus.Request(), timeout_s=1.0)
    sim_ctx.spin_for(0.01)
    assert future.result().status.name == "/veh1/server"


def test_service_without_server_fails_at_once(sim_ctx):
    caller = sim_ctx.add_node(Caller, "caller", "/veh1")
    future = caller.missing.call_async(carma_msgs.GetStatus.Request(), timeout_s=1.0)
    sim_ctx.spin_for(0.0)
    with pytest.raises(ServiceError, match="no server"):
        future.result()


def test_service_times_out_in_simulated_time(sim_ctx):
    server = sim_ctx.add_node(Server, "server", "/veh1")
    caller = sim_ctx.add_node(Caller, "caller", "/veh1")
    server.deactivate()  # deactivated servers answer with an error ...
    sim_ctx.transport._servers["/veh1/server/get_status"] = lambda req, reply: None  # ... this one never does
    future = caller.status.call_async(carma_msgs.GetStatus.Request(), timeout_s=0.5)
    sim_ctx.spin_for(0.49)
    assert not future.done()
    sim_ctx.spin_for(0.02)
    with pytest.raises(ServiceTimeout, match="no response within 0.5 s"):
        future.result()


def test_handler_returning_wrong_type_is_an_error(sim_ctx):
    sim_ctx.add_node(Server, "server", "/veh1")
    caller = sim_ctx.add_node(Caller, "caller", "/veh1")
    future = caller.wrong.call_async(carma_msgs.GetDriverApi.Request())
    sim_ctx.spin_for(0.01)
    with pytest.raises(ServiceError, match="returned str"):
        future.result()


def test_raising_handler_is_an_error_not_a_crash(sim_ctx):
    sim_ctx.add_node(Server, "server", "/veh1")
    caller = sim_ctx.add_node(Caller, "caller", "/veh1")
    future = caller.broken.call_async(carma_msgs.SetEnableRobotic.Request(enable=True))
    sim_ctx.spin_for(0.01)
    with pytest.raises(ServiceError, match="ValueError: bad state"):
        future.result()


def test_blocking_call_spins_the_context(sim_ctx):
    sim_ctx.add_node(Server, "server", "/veh1")
    caller = sim_ctx.add_node(Caller, "caller", "/veh1")
    assert caller.status.call(carma_msgs.GetStatus.Request()).status.status == 1


def test_every_node_writes_to_the_log_topic_and_file(tmp_path):
    log_file = tmp_path / "carma.log"
    ctx = Context.simulated(log_file=log_file)
    heard = []

    class Listener(Node):
        def on_configure(self):
            self.create_subscription(carma_msgs.Log, "/rosout", heard.append)

    ctx.add_node(Listener, "listener")
    talker = ctx.add_node(Recording, "talker", "/veh1")
    ctx.spin_for(1.5)
    talker.log.warn("gap too small")
    ctx.spin_for(0.0)
    ctx.shutdown()
    assert [(m.name, m.level, m.msg) for m in heard] == [("/veh1/talker", 30, "gap too small")]
    assert heard[0].stamp.sec == 1 and heard[0].stamp.nanosec == 500_000_000
    text = log_file.read_text()
    assert "WARN" in text and "/veh1/talker: gap too small" in text and "1.500" in text
