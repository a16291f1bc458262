"""The world node on the simulated device bus, and the scenario runner."""

import numpy as np
import pytest

from carma import msgs
from carma.core import Context, Node
from carma.msgs import carma_msgs
from carma.sim.runner import ScenarioRunner
from carma.sim.scenario import load_scenario, parse_scenario
from carma.sim.world_node import WorldNode

SCENARIO = {
    "name": "bus",
    "road": "arterial_signal",
    "duration_s": 10.0,
    "infrastructure": [{"id": "rsu1", "downtrack_m": 600, "offset_m": 10}],
    "vehicles": [
        {"id": "veh1", "type": "carma", "lane": 0, "downtrack_m": 400, "speed_mps": 15,
         "driver": {"reaction_time_s": 1.0, "reaction_jitter_s": 0.0}},
        {"id": "veh2", "type": "carma", "lane": 1, "downtrack_m": 300, "speed_mps": 15},
    ],
    "radio": {"dsrc": {"latency_s": 0.003, "jitter_s": 0.0, "distance_loss_exponent": 0.0},
              "cellular": {"setup_delay_s": 2.0, "latency_s": 0.05, "jitter_s": 0.0}},
    "events": [{"type": "driver_fault", "vehicle": "veh1", "at_s": 1.0, "device": "gnss",
                "kind": "dropout", "duration_s": 2.0}],
}


class Probe(Node):
    """Records messages of the topics it is given."""

    def __init__(self, *args, topics=(), **kwargs):
        self._topics = topics
        self.got = {}
        super().__init__(*args, **kwargs)

    def on_configure(self):
        for topic, msg_type in self._topics:
            self.got[topic] = []
            self.create_subscription(msg_type, topic, lambda m, t=topic: self.got[t].append((self.now(), m)))
        self.tx = self.create_publisher(carma_msgs.SimRadioFrame, "/sim/radio/tx")
        self.cmd = self.create_publisher(carma_msgs.SimActuatorCommand, "/veh1/sim/actuator_cmd")
        self.ui = self.create_publisher(carma_msgs.UiInstruction, "/veh1/ui/instructions")


TOPICS = [
    ("/veh1/sim/truth", carma_msgs.SimVehicleTruth),
    ("/veh1/sim/surroundings", carma_msgs.SimObjectList),
    ("/veh1/sim/faults", carma_msgs.SimFault),
    ("/rsu1/sim/radio/rx", carma_msgs.SimRadioFrame),
    ("/veh2/sim/radio/rx", carma_msgs.SimRadioFrame),
    ("/veh1/sim/radio/rx", carma_msgs.SimRadioFrame),
    ("/sim/events", carma_msgs.SimEvent),
    ("/sim/world_state", carma_msgs.SimWorldState),
    ("/sim/signals", carma_msgs.SimSignalState),
]


@pytest.fixture
def bus():
    runner = ScenarioRunner(parse_scenario(SCENARIO, "<bus>"), seed=3)
    ctx = runner.build()
    probe = ctx.add_node(Probe, "probe", namespace="/test", topics=TOPICS)
    yield runner, ctx, probe
    ctx.shutdown()


def test_truth_published_every_step_with_geodetic_position(bus):
    runner, ctx, probe = bus
    ctx.spin_for(1.0)
    got = probe.got["/veh1/sim/truth"]
    assert [round(t, 6) for t, _ in got] == [round(0.1 * k, 6) for k in range(1, 11)]
    msg = got[-1][1]
    assert msg.vehicle_id == "veh1" and msg.lane_index == 0
    assert 38.95 < msg.latitude_deg < 38.97 and -77.16 < msg.longitude_deg < -77.14
    assert msgs.to_seconds(msg.header.stamp) == pytest.approx(1.0)


def test_surroundings_hold_the_other_vehicle_in_the_body_frame(bus):
    runner, ctx, probe = bus
    ctx.spin_for(0.2)
    objs = probe.got["/veh1/sim/surroundings"][-1][1].objects
    assert [o.vehicle_id for o in objs] == ["veh2"]
    o = objs[0]
    assert o.x_m == pytest.approx(-100.0, abs=0.5) and o.y_m == pytest.approx(3.5, abs=0.01)
    assert o.connected and o.object_class == carma_msgs.ExternalObject.CLASS_VEHICLE


def test_actuator_command_topic_engages_the_robotic_controller(bus):
    runner, ctx, probe = bus
    ctx.spin_for(0.5)
    probe.create_timer(0.1, lambda: probe.cmd.publish(carma_msgs.SimActuatorCommand(
        vehicle_id="veh1", mode=carma_msgs.SimActuatorCommand.MODE_ACCEL, accel_mps2=-1.0)))
    ctx.spin_for(2.0)
    last = probe.got["/veh1/sim/truth"][-1][1]
    assert last.actuators_enabled
    assert last.accel_mps2 < -0.8


def test_ui_instruction_topic_prompts_the_human(bus):
    runner, ctx, probe = bus
    ctx.spin_for(0.5)
    probe.ui.publish(carma_msgs.UiInstruction(
        type=carma_msgs.UiInstruction.ACK_REQUIRED,
        action=carma_msgs.UiInstruction.ACTION_LANE_CHANGE_LEFT))
    ctx.spin_for(7.0)
    kinds = [(t, m.kind_name) for t, m in probe.got["/sim/events"]]
    started = [t for t, k in kinds if k == "lane_change_started"]
    assert started and started[0] == pytest.approx(1.6, abs=0.11)
    assert probe.got["/veh1/sim/truth"][-1][1].lane_index == 1


def test_driver_fault_published_for_the_drivers(bus):
    runner, ctx, probe = bus
    ctx.spin_for(2.0)
    faults = probe.got["/veh1/sim/faults"]
    assert len(faults) == 1
    fault = faults[0][1]
    assert (fault.device, fault.kind, fault.duration_s) == ("gnss", "dropout", 2.0)
    assert any(m.kind == carma_msgs.SimEvent.DRIVER_FAULT for _, m in probe.got["/sim/events"])


def test_dsrc_frame_delivered_to_others_at_latency(bus):
    runner, ctx, probe = bus
    ctx.spin_for(0.55)
    probe.tx.publish(carma_msgs.SimRadioFrame(
        channel=carma_msgs.SimRadioFrame.CHANNEL_DSRC, sender_id="veh1", psid=0x20,
        payload=np.frombuffer(b"\x01\x02\x03", dtype=np.uint8)))
    ctx.spin_for(0.1)
    for receiver in ("/rsu1/sim/radio/rx", "/veh2/sim/radio/rx"):
        (t, frame), = probe.got[receiver]
        assert t == pytest.approx(0.553)
        assert bytes(frame.payload) == b"\x01\x02\x03" and frame.sender_id == "veh1"
        assert msgs.to_seconds(frame.header.stamp) == pytest.approx(0.553)
    assert probe.got["/veh1/sim/radio/rx"] == []


def test_a_receiver_cannot_change_what_another_hears(bus):
    """Receptions share the frame's bytes read-only; each has its own message and stamp."""
    runner, ctx, probe = bus
    ctx.spin_for(0.55)
    probe.tx.publish(carma_msgs.SimRadioFrame(
        channel=carma_msgs.SimRadioFrame.CHANNEL_DSRC, sender_id="veh1", psid=0x20,
        payload=np.frombuffer(b"\x01\x02\x03", dtype=np.uint8).copy()))
    ctx.spin_for(0.1)
    (_, at_rsu), = probe.got["/rsu1/sim/radio/rx"]
    (_, at_veh2), = probe.got["/veh2/sim/radio/rx"]
    assert at_rsu is not at_veh2 and at_rsu.header is not at_veh2.header
    with pytest.raises(ValueError, match="read-only"):
        at_rsu.payload[0] = 0xFF
    assert bytes(at_veh2.payload) == b"\x01\x02\x03"


def test_cellular_frame_waits_for_connection_setup(bus):
    runner, ctx, probe = bus
    ctx.spin_for(1.0)
    for _ in range(2):
        probe.tx.publish(carma_msgs.SimRadioFrame(
            channel=carma_msgs.SimRadioFrame.CHANNEL_CELLULAR, sender_id="rsu1", target_id="veh2",
            payload=np.frombuffer(b"hi", dtype=np.uint8)))
    ctx.spin_for(3.0)
    times = [t for t, _ in probe.got["/veh2/sim/radio/rx"]]
    assert times == pytest.approx([3.05, 3.05])
    assert probe.got["/veh1/sim/radio/rx"] == []


def test_bad_radio_frame_is_dropped_with_a_warning(bus):
    runner, ctx, probe = bus
    probe.tx.publish(carma_msgs.SimRadioFrame(channel=carma_msgs.SimRadioFrame.CHANNEL_CELLULAR,
                                              sender_id="veh1"))
    ctx.spin_for(0.2)
    assert runner.world_node.stats["bad_frames"] == 1
    assert ctx.callback_errors == []


def test_world_state_and_signals_published_at_their_rates(bus):
    runner, ctx, probe = bus
    ctx.spin_for(1.0)
    states = probe.got["/sim/world_state"]
    assert len(states) == 10
    last = states[-1][1]
    assert [v.vehicle_id for v in last.vehicles] == ["veh1", "veh2"]
    assert last.kinds.tolist() == [2, 2] and last.road == "arterial_signal"
    signals = probe.got["/sim/signals"]
    assert len(signals) == 10
    groups = {g.group_id: g for g in signals[-1][1].groups}
    assert groups[2].state == carma_msgs.SimSignalGroup.STATE_GREEN
    assert groups[2].time_to_change_s == pytest.approx(29.0)
    assert groups[2].lanes.tolist() == [0, 1]


def _short_report(seed, duration=20.0):
    report = ScenarioRunner(load_scenario("freeway_idm"), seed=seed).run(duration)
    report.pop("wall_time_s")
    report.pop("real_time_factor")
    return report


def test_same_seed_same_report():
    assert _short_report(5) == _short_report(5)


def test_different_seed_different_traffic():
    assert _short_report(5)["traffic"] != _short_report(6)["traffic"]


def test_carma_vehicle_in_idm_traffic_runs_without_collision():
    report = ScenarioRunner(load_scenario("freeway_idm"), seed=1).run(30.0)
    assert report["collisions"] == 0
    assert report["sim_time_s"] == pytest.approx(30.0)
    assert report["vehicles"]["veh1"]["distance_m"] > 500.0
    assert report["traffic"]["spawned"] > 20
    assert report["callback_errors"] == []


class CountingMetric:
    name = "truth_count"

    def attach(self, ctx):
        self.count = 0

        class Counter(Node):
            def on_configure(inner):
                inner.create_subscription(carma_msgs.SimVehicleTruth, "/veh1/sim/truth",
                                          lambda m: setattr(self, "count", self.count + 1))
        ctx.add_node(Counter, "counter", namespace="/metrics")

    def finish(self):
        return {"truth_messages": self.count}


def test_vehicle_factory_and_metric_collectors_are_called():
    seen = []
    runner = ScenarioRunner(load_scenario("freeway_idm"), seed=1,
                            vehicle_factory=lambda ctx, spec: seen.append(
                                (spec.id, spec.route, spec.lane, spec.downtrack_m, spec.config)),
                            metrics=[CountingMetric()])
    report = runner.run(2.0)
    assert seen == [("veh1", "freeway_straight", 1, 300.0, {})]
    assert report["metrics"] == {"truth_count": {"truth_messages": 20}}


def test_step_override_changes_the_world_step():
    runner = ScenarioRunner(load_scenario("freeway_idm"), seed=1, step_s=0.05)
    runner.run(1.0)
    assert runner.world_node.world.steps == 20


def test_world_node_builds_its_world_from_the_scenario_parameter():
    ctx = Context.simulated(seed=2)
    node = ctx.add_node(WorldNode, "world", namespace="/sim", params={"scenario": "signal_approach"})
    ctx.spin_for(1.0)
    assert node.world.road.name == "arterial_signal" and node.world.steps == 10
    ctx.shutdown()


def _world_state_trace(seed):
    runner = ScenarioRunner(load_scenario("freeway_idm"), seed=seed)
    ctx = runner.build()
    probe = ctx.add_node(Probe, "probe", namespace="/test",
                         topics=[("/sim/world_state", carma_msgs.SimWorldState)])
    ctx.spin_for(10.0)
    trace = [msgs.serialize(m) for _, m in probe.got["/sim/world_state"]]
    ctx.shutdown()
    return trace


def test_same_seed_same_trace_message_for_message():
    a, b = _world_state_trace(8), _world_state_trace(8)
    assert len(a) == 100 and a == b


def test_bad_actuator_mode_is_rejected_without_stopping_the_world(bus):
    runner, ctx, probe = bus
    probe.cmd.publish(carma_msgs.SimActuatorCommand(vehicle_id="veh1", mode=9))
    ctx.spin_for(0.35)
    assert runner.world_node.stats["bad_commands"] == 1
    assert runner.world_node.world.steps == 3 and ctx.callback_errors == []
