"""The interface manager node with the real simulated drivers on a fake device bus."""

from __future__ import annotations

import sys

import pytest

from carma.core import Context
from carma.core.node import Node
from carma.drivers.launch import DriverSpec, start_driver, start_drivers
from carma.drivers.registry import DriverRegistry
from carma.interface_manager import ImState, InterfaceManagerNode
from carma.msgs import carma_msgs, header

A = carma_msgs.SystemAlert
ALL = [DriverSpec("sim_gnss", "gnss", {"seed": 1}), DriverSpec("sim_controller", "controller"),
       DriverSpec("sim_radar", "radar", {"seed": 2}), DriverSpec("sim_steering", "steering")]
NO_RADAR = [spec for spec in ALL if spec.name != "radar"]


class World(Node):
    """Device bus stand-in; also records system alerts."""

    def on_configure(self) -> None:
        self.alerts: list = []
        self.capabilities: list = []
        self.host_valid: bool | None = None
        self.truth = self.create_publisher(carma_msgs.SimVehicleTruth, "/veh1/sim/truth")
        self.sur = self.create_publisher(carma_msgs.SimObjectList, "/veh1/sim/surroundings")
        self.faults = self.create_publisher(carma_msgs.SimFault, "/veh1/sim/faults")
        self.query = self.create_client(carma_msgs.GetDriversWithCapability,
                                        "/veh1/interface_manager/get_drivers_with_capability")
        self.create_subscription(A, "/veh1/system_alert", self.alerts.append)
        self.create_subscription(carma_msgs.SystemCapability, "/veh1/interface_manager/capabilities",
                                 self.capabilities.append)
        self.host = self.create_publisher(carma_msgs.HostState, "/veh1/environment/host_state")
        self.create_timer(0.1, self.tick)

    def tick(self) -> None:
        now = self.now()
        self.truth.publish(carma_msgs.SimVehicleTruth(header=header(now), vehicle_id="veh1", speed_mps=10.0))
        self.sur.publish(carma_msgs.SimObjectList(header=header(now), vehicle_id="veh1"))
        if self.host_valid is not None:
            self.host.publish(carma_msgs.HostState(header=header(now), position_valid=self.host_valid))

    def forward_sensing(self) -> list[bool]:
        """forward_sensing of each capability message, consecutive repeats folded."""
        out: list[bool] = []
        for msg in self.capabilities:
            if not out or out[-1] != msg.forward_sensing:
                out.append(msg.forward_sensing)
        return out

    def types(self) -> list[int]:
        return [a.type for a in self.alerts]

    def fault(self, device: str, kind: str, duration_s: float = 0.0) -> None:
        self.faults.publish(carma_msgs.SimFault(header=header(self.now()), vehicle_id="veh1", device=device,
                                                kind=kind, duration_s=duration_s))


def rig(specs=ALL, im_params=None, registry=None):
    ctx = Context.simulated(seed=1)
    world = ctx.add_node(World, "world", "/sim")
    im = ctx.add_node(InterfaceManagerNode, "interface_manager", "/veh1",
                      {"driver_wait_time_s": 2.0, "state_alert_period_s": 0.0, **(im_params or {})})
    drivers = start_drivers(ctx, "veh1", specs, registry)
    return ctx, world, im, drivers


def test_all_drivers_present_gives_drivers_ready_after_wait() -> None:
    ctx, world, im, _ = rig()
    ctx.spin_for(1.9)
    assert A.DRIVERS_READY not in world.types()
    ctx.spin_for(0.3)
    assert world.types() == [A.DRIVERS_READY]
    assert world.alerts[0].source == "/veh1/interface_manager"
    assert im.monitor.state is ImState.DRIVERS_READY


def test_capability_query_returns_driver_and_its_api() -> None:
    ctx, world, *_ = rig()
    ctx.spin_for(2.5)
    reply = world.query.call(carma_msgs.GetDriversWithCapability.Request(capability="lon_controller"))
    assert list(reply.driver_names) == ["/veh1/drivers/controller"]
    assert set(reply.api) == {"/veh1/drivers/controller/cmd", "/veh1/drivers/controller/enable_robotic",
                              "/veh1/drivers/controller/robot_status"}
    empty = world.query.call(carma_msgs.GetDriversWithCapability.Request(capability="lightbar"))
    assert list(empty.driver_names) == [] and list(empty.api) == []


def test_missing_controller_gives_not_ready() -> None:
    specs = [s for s in ALL if s.name != "controller"]
    ctx, world, im, _ = rig(specs, {"expected_drivers": ["/veh1/drivers/controller"]})
    ctx.spin_for(3.0)
    assert world.types() == [A.NOT_READY]
    assert "lon_controller (no driver reported it)" in world.alerts[0].description
    assert "never reported: /veh1/drivers/controller" in world.alerts[0].description


def test_late_controller_turns_not_ready_into_ready() -> None:
    specs = [s for s in ALL if s.name != "controller"]
    ctx, world, im, _ = rig(specs)
    ctx.spin_for(3.0)
    start_driver(ctx, "veh1", DriverSpec("sim_controller", "controller"))
    ctx.spin_for(0.5)
    assert world.types() == [A.NOT_READY, A.DRIVERS_READY]


def test_controller_failing_post_gives_not_ready() -> None:
    ctx = Context.simulated(seed=1)
    world = ctx.add_node(World, "world", "/sim")
    ctx.add_node(InterfaceManagerNode, "interface_manager", "/veh1",
                 {"driver_wait_time_s": 4.0, "state_alert_period_s": 0.0})
    start_drivers(ctx, "veh1", ALL)
    world.fault("controller", "fault")       # the controller is broken from power-on
    ctx.spin_for(5.0)
    assert world.types() == [A.WARNING, A.NOT_READY]
    assert "/veh1/drivers/controller FAULT: POST failed" in world.alerts[0].description
    assert "/veh1/drivers/controller FAULT" in world.alerts[1].description


def test_controller_fault_mid_run_is_a_warning_and_recovers() -> None:
    ctx, world, im, _ = rig()
    ctx.spin_for(5.0)
    world.fault("controller", "fault", 2.0)
    ctx.spin_for(0.3)
    assert world.types() == [A.DRIVERS_READY, A.WARNING]
    assert "critical capability 'lon_controller' lost" in world.alerts[-1].description
    assert im.monitor.state is ImState.CAPABILITY_LOST
    assert not world.capabilities[-1].lon_control
    ctx.spin_for(2.0)
    assert world.types() == [A.DRIVERS_READY, A.WARNING, A.CAUTION, A.DRIVERS_READY]
    assert im.monitor.state is ImState.DRIVERS_READY and world.capabilities[-1].lon_control


def test_gnss_gap_of_0_6_s_is_no_latched_shutdown() -> None:
    ctx, world, im, _ = rig()
    ctx.spin_for(5.0)
    world.fault("gnss", "dropout", 0.6)
    ctx.spin_for(0.4)
    assert world.types() == [A.DRIVERS_READY]  # not stale yet (5 periods = 0.5 s)
    ctx.spin_for(1.3)
    assert world.types() == [A.DRIVERS_READY, A.WARNING, A.CAUTION, A.DRIVERS_READY]
    assert "critical capability 'position' lost" in world.alerts[1].description
    lost = [m for m in world.capabilities if not m.position and m.header.stamp.sec >= 5]
    assert lost                                   # no host state here: nothing bridges the gap
    assert any("position: /veh1/drivers/gnss FAULT" in r for r in lost[0].reasons)
    assert world.capabilities[-1].position and im.monitor.state is ImState.DRIVERS_READY


def test_gnss_gap_is_bridged_while_the_host_state_is_valid() -> None:
    ctx, world, im, _ = rig()
    world.host_valid = True
    ctx.spin_for(5.0)
    world.fault("gnss", "dropout", 3.0)
    ctx.spin_for(1.0)
    last = world.capabilities[-1]
    assert last.position and any(r.startswith("position bridged by dead reckoning") for r in last.reasons)
    world.host_valid = False          # dead reckoning exhausted
    ctx.spin_for(0.3)
    last = world.capabilities[-1]
    assert not last.position and any("dead reckoning exhausted" in r for r in last.reasons)
    world.host_valid = True
    ctx.spin_for(2.5)
    assert world.capabilities[-1].position
    assert not any(r.startswith("position") for r in world.capabilities[-1].reasons)


def test_controller_node_dying_is_a_warning_after_silence() -> None:
    ctx, world, im, drivers = rig()
    ctx.spin_for(5.0)
    controller = next(d for d in drivers if d.name == "controller")
    controller._active = False  # the process hangs: it stops publishing without saying goodbye
    ctx.spin_for(2.9)
    assert world.types() == [A.DRIVERS_READY]
    ctx.spin_for(1.2)
    assert world.types() == [A.DRIVERS_READY, A.WARNING]
    assert "silent" in world.alerts[-1].description and not world.capabilities[-1].lon_control


def test_clean_controller_shutdown_is_a_warning_at_once() -> None:
    ctx, world, im, drivers = rig()
    ctx.spin_for(5.0)
    next(d for d in drivers if d.name == "controller").shutdown()  # publishes OFF
    ctx.spin_for(0.2)
    assert world.types() == [A.DRIVERS_READY, A.WARNING]
    assert "lon_controller" in world.alerts[-1].description


def test_controller_never_found_is_fatal_after_give_up() -> None:
    ctx, world, im, _ = rig([s for s in ALL if s.name != "controller"], {"give_up_after_s": 3.0})
    ctx.spin_for(4.9)
    assert world.types() == [A.NOT_READY]
    ctx.spin_for(0.3)
    assert world.types() == [A.NOT_READY, A.FATAL]
    assert "lon_controller" in world.alerts[-1].description and im.monitor.state is ImState.FATAL


def test_radar_disabled_means_no_forward_sensing_from_the_start() -> None:
    ctx, world, im, _ = rig(NO_RADAR)
    ctx.spin_for(3.0)
    assert world.capabilities and all(not m.forward_sensing for m in world.capabilities)
    assert "forward_sensing: no forward sensor driver" in world.capabilities[-1].reasons
    assert A.DRIVERS_READY in world.types()      # the vehicle starts; guidance must not engage


def test_radar_dropout_is_a_state_false_during_it_true_after() -> None:
    ctx, world, im, _ = rig()
    ctx.spin_for(5.0)
    assert world.capabilities[-1].forward_sensing
    world.fault("radar", "dropout", 5.0)
    ctx.spin_for(1.0)
    last = world.capabilities[-1]
    assert not last.forward_sensing
    assert any(r.startswith("forward_sensing: /veh1/drivers/radar FAULT") and "surroundings" in r
               for r in last.reasons)
    ctx.spin_for(4.5)
    assert world.capabilities[-1].forward_sensing
    assert world.forward_sensing() == [False, True, False, True]   # POST, ready, dropout, back
    assert im.monitor.state is ImState.DRIVERS_READY


def test_capabilities_published_every_period_and_on_change() -> None:
    ctx, world, im, _ = rig(im_params={"capability_period_s": 1.0})
    ctx.spin_for(5.05)
    stamps = [m.header.stamp.sec + m.header.stamp.nanosec * 1e-9 for m in world.capabilities]
    periodic = [t for t in stamps if abs(t - round(t)) < 1e-6 and t >= 1.0]
    assert len(periodic) >= 5
    assert len(stamps) > len(periodic)          # plus the changes (drivers finishing POST)


def test_radar_fault_is_a_warning_and_marks_capability_degraded() -> None:
    ctx, world, im, _ = rig()
    ctx.spin_for(5.0)
    world.fault("radar", "fault", 2.0)
    ctx.spin_for(0.3)
    assert world.types() == [A.DRIVERS_READY, A.WARNING]
    assert "capability sensor unavailable" in world.alerts[-1].description
    ctx.spin_for(2.0)
    assert world.types() == [A.DRIVERS_READY, A.WARNING, A.CAUTION]
    assert im.monitor.state is ImState.DRIVERS_READY


def test_driver_that_fails_to_import_is_reported(tmp_path, monkeypatch) -> None:
    (tmp_path / "acme_missing_sdk_radar.py").write_text("import acme_radar_sdk_not_installed\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    from importlib.metadata import EntryPoint

    registry = DriverRegistry(entry_points=[EntryPoint("acme_radar", "acme_missing_sdk_radar:Radar",
                                                       "carma.drivers")])
    specs = [*ALL, DriverSpec("acme_radar", "acme_radar", capabilities=("sensor",))]
    try:
        ctx, world, im, _ = rig(specs, registry=registry)
        ctx.spin_for(3.0)
    finally:
        sys.modules.pop("acme_missing_sdk_radar", None)
    descriptions = [a.description for a in world.alerts if a.type == A.WARNING]
    assert any("failed to load" in d and "acme_radar_sdk_not_installed" in d for d in descriptions)
    assert A.DRIVERS_READY in world.types()  # a broken optional driver does not stop the platform
    assert im.monitor.driver("/veh1/drivers/acme_radar").status == carma_msgs.DriverStatus.FAULT


def test_state_is_reannounced_periodically() -> None:
    ctx, world, *_ = rig(im_params={"state_alert_period_s": 1.0})
    ctx.spin_for(5.05)
    assert world.types().count(A.DRIVERS_READY) >= 3


@pytest.mark.parametrize("params,match", [({"driver_wait_time_s": -1.0}, "driver_wait_time_s"),
                                          ({"capabilities": {"sensor": {"critcal": True}}}, "critcal"),
                                          ({"wait": 1.0}, "unknown key")])
def test_bad_parameters_are_config_errors(params, match: str) -> None:
    from carma.core.errors import ConfigError

    ctx = Context.simulated(seed=1)
    try:
        node = ctx.add_node(InterfaceManagerNode, "interface_manager", "/veh1", params)
    except ConfigError as exc:
        assert match in str(exc)
        return
    assert not node.is_active and match in ctx.failures[0][2]
