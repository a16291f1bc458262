"""Policy in the driver base: POST errors, device I/O errors and reports never escape."""

from __future__ import annotations

import pytest

from carma.core import Context
from carma.core.errors import ConfigError
from carma.core.node import Node
from carma.drivers.base import Driver
from carma.drivers.errors import DeviceError
from carma.drivers.health import StreamSpec
from carma.msgs import carma_msgs, std_msgs


class Flaky(Driver):
    """A test driver whose 'device' is a std_msgs/String topic; 'bad' payloads raise."""

    capabilities = ("sensor",)
    streams = (StreamSpec("data", expected_rate_hz=10.0),)

    def setup_device(self) -> None:
        self.create_device_subscription(std_msgs.String, "/dev/flaky", self.on_data, stream="data")

    def on_data(self, msg) -> None:
        if msg.data == "bad":
            raise DeviceError("checksum mismatch")
        if msg.data == "bug":
            raise ZeroDivisionError("division by zero")


class BrokenProbe(Driver):
    capabilities = ("sensor",)

    def post_device(self) -> str:
        raise RuntimeError("vendor SDK crashed")


class Device(Node):
    def on_configure(self) -> None:
        self.payload = "ok"
        self.statuses: list = []
        pub = self.create_publisher(std_msgs.String, "/dev/flaky")
        self.create_subscription(carma_msgs.DriverStatus, "/veh1/drivers/discovery", self.statuses.append)
        self.create_timer(0.1, lambda: pub.publish(std_msgs.String(data=self.payload)))


def rig(cls=Flaky, params=None):
    ctx = Context.simulated(seed=1)
    dev = ctx.add_node(Device, "device", "/test")
    drv = ctx.add_node(cls, "flaky", "/veh1/drivers", params or {"post_timeout_s": 1.0})
    return ctx, dev, drv


@pytest.mark.parametrize("payload,text", [("bad", "checksum mismatch"), ("bug", "ZeroDivisionError")])
def test_device_io_error_becomes_fault_and_clears(payload: str, text: str) -> None:
    ctx, dev, drv = rig()
    ctx.spin_for(1.0)
    dev.payload = payload
    ctx.spin_for(0.5)
    assert dev.statuses[-1].status == carma_msgs.DriverStatus.FAULT and text in dev.statuses[-1].message
    dev.payload = "ok"
    ctx.spin_for(0.5)
    assert dev.statuses[-1].status == carma_msgs.DriverStatus.OPERATIONAL
    assert ctx.callback_errors == []


def test_crashing_probe_fails_post_without_crashing() -> None:
    ctx, dev, drv = rig(BrokenProbe)
    ctx.spin_for(1.5)
    last = dev.statuses[-1]
    assert last.status == carma_msgs.DriverStatus.FAULT
    assert "RuntimeError: vendor SDK crashed" in last.message
    assert drv.is_active and ctx.failures == []


def test_report_degraded_and_clear() -> None:
    ctx, dev, drv = rig()
    ctx.spin_for(1.0)
    drv.report_degraded("one antenna lost")
    assert dev.statuses[-1].status == carma_msgs.DriverStatus.OPERATIONAL  # published on the next spin
    ctx.spin_for(0.05)
    assert dev.statuses[-1].status == carma_msgs.DriverStatus.DEGRADED
    drv.report_degraded(None)
    ctx.spin_for(0.05)
    assert dev.statuses[-1].status == carma_msgs.DriverStatus.OPERATIONAL


def test_status_change_is_published_immediately_not_at_next_second() -> None:
    ctx, dev, drv = rig()
    ctx.spin_for(1.25)
    n = len(dev.statuses)
    drv.report_fault("bus off")
    ctx.spin_for(0.01)
    assert len(dev.statuses) == n + 1 and dev.statuses[-1].status == carma_msgs.DriverStatus.FAULT


def test_unknown_parameter_is_a_config_error() -> None:
    ctx = Context.simulated(seed=1)
    with pytest.raises(ConfigError, match="post_timeout"):
        ctx.add_node(Flaky, "flaky", "/veh1/drivers", {"post_timeout": 1.0})


def test_vehicle_id_comes_from_the_namespace() -> None:
    ctx, dev, drv = rig()
    assert drv.vehicle_id == "veh1"


def test_driver_at_root_namespace_needs_vehicle_id() -> None:
    ctx = Context.simulated(seed=1)
    node = ctx.add_node(Flaky, "flaky", "/", {})
    assert not node.is_active and ctx.failures and "vehicle_id" in ctx.failures[0][2]
