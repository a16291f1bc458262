"""The simulated drivers against the real simulated world (carma.sim.world_node.WorldNode)."""

from __future__ import annotations

import pytest

from carma.core import Context
from carma.core.node import Node
from carma.drivers.launch import DriverSpec, start_drivers
from carma.interface_manager import InterfaceManagerNode
from carma.msgs import carma_msgs, header

world_node = pytest.importorskip("carma.sim.world_node")

SPECS = [DriverSpec(d, n) for d, n in [("sim_gnss", "gnss"), ("sim_can", "can"), ("sim_controller", "controller"),
                                        ("sim_steering", "steering"), ("sim_radar", "radar"), ("sim_dsrc", "dsrc"),
                                        ("sim_cellular", "cellular")]]


class Guidance(Node):
    def on_configure(self) -> None:
        v = self.params["vehicle"]
        self.alerts: list = []
        self.truth: list = []
        self.radar: list = []
        self.commanding = False
        self.create_subscription(carma_msgs.SystemAlert, f"/{v}/system_alert", self.alerts.append)
        self.create_subscription(carma_msgs.SimVehicleTruth, f"/{v}/sim/truth", self.truth.append)
        self.create_subscription(carma_msgs.RadarObjectList, f"/{v}/drivers/radar/objects", self.radar.append)
        self.cmd = self.create_publisher(carma_msgs.SpeedAccel, f"/{v}/drivers/controller/cmd")
        self.enable = self.create_client(carma_msgs.SetEnableRobotic, f"/{v}/drivers/controller/enable_robotic")
        self.create_timer(0.1, self.tick)

    def tick(self) -> None:
        if self.commanding:
            self.cmd.publish(carma_msgs.SpeedAccel(header=header(self.now()), speed_mps=15.0, max_accel_mps2=1.0))


def test_drivers_drive_the_simulated_vehicle() -> None:
    ctx = Context.simulated(seed=3)
    world = ctx.add_node(world_node.WorldNode, "world", "/sim", {"scenario": "freeway_idm"})
    vid = world.world.carma_ids[0]
    ctx.add_node(InterfaceManagerNode, "interface_manager", f"/{vid}")
    start_drivers(ctx, vid, SPECS)
    g = ctx.add_node(Guidance, "guidance", "/test", {"vehicle": vid})
    ctx.spin_for(2.5)
    assert [a.type for a in g.alerts] == [carma_msgs.SystemAlert.DRIVERS_READY]
    assert g.radar and g.radar[-1].objects  # freeway traffic ahead
    assert g.enable.call(carma_msgs.SetEnableRobotic.Request(enable=True)).success
    g.commanding = True
    ctx.spin_for(15.0)
    assert g.truth[-1].actuators_enabled and g.truth[-1].speed_mps == pytest.approx(15.0, abs=0.3)
    g.commanding = False  # guidance dies: the controller times out and slows the vehicle
    ctx.spin_for(3.0)
    assert g.truth[-1].speed_mps < 12.0
    assert ctx.callback_errors == [] and ctx.failures == []
