"""The driver contract suite: every driver, simulated or real, passes these checks.

A driver enters the suite through a :class:`DriverHarness`: its registry name, its
parameters, the capabilities it must declare, and a ``start_device`` function that makes
its device deliver data inside a context (for simulated drivers: a fake device bus; for a
real driver: e.g. a UDP or virtual-CAN replay on 127.0.0.1) and returns a
:class:`DeviceFeed` that can silence and resume the device.

Each check is a plain function ``check_x(harness)``; a test module parametrises
``CONTRACT_CHECKS`` x its harnesses, so every (driver, check) pair is its own test::

    @pytest.mark.parametrize("check", CONTRACT_CHECKS, ids=lambda c: c.__name__)
    @pytest.mark.parametrize("harness", HARNESSES, ids=lambda h: h.id)
    def test_driver_contract(harness, check):
        check(harness)
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any, Protocol

from carma.core import Context
from carma.core.node import Node
from carma.drivers.base import Driver
from carma.drivers.registry import DriverRegistry, default_registry
from carma.msgs import carma_msgs, header

VEHICLE = "veh1"
DISCOVERY = f"/{VEHICLE}/drivers/discovery"
KNOWN_CAPABILITIES = {"can", "sensor", "position", "comms", "dsrc", "cellular", "lon_controller", "lat_controller",
                      "lightbar"}
OFF, OPERATIONAL, DEGRADED, FAULT = (carma_msgs.DriverStatus.OFF, carma_msgs.DriverStatus.OPERATIONAL,
                                     carma_msgs.DriverStatus.DEGRADED, carma_msgs.DriverStatus.FAULT)


class DeviceFeed(Protocol):
    """Control over a driver's device during a check."""

    def stop(self) -> None:
        """The device goes silent (unplugged)."""

    def resume(self) -> None:
        """The device delivers data again."""


@dataclass(frozen=True)
class DriverHarness:
    """How to run one driver through the contract."""

    id: str
    driver: str                                   # registry name
    node_name: str
    capabilities: frozenset[str]
    start_device: Callable[[Context, str], DeviceFeed]
    params: Mapping[str, Any] = field(default_factory=dict)
    post_timeout_s: float = 1.0
    registry: DriverRegistry | None = None        # default: built-ins plus installed entry points

    def load(self) -> type:
        return (self.registry or default_registry()).load(self.driver)


# ----------------------------------------------------------------------- sim feed
class SimBusFeed(Node):
    """A stand-in for the simulated world's device bus: truth and surroundings at 10 Hz."""

    def on_configure(self) -> None:
        self.enabled = True
        vehicle = self.params.get("vehicle", VEHICLE)
        self.truth_pub = self.create_publisher(carma_msgs.SimVehicleTruth, f"/{vehicle}/sim/truth")
        self.sur_pub = self.create_publisher(carma_msgs.SimObjectList, f"/{vehicle}/sim/surroundings")
        self.vehicle = vehicle
        self.create_timer(0.1, self.tick)

    def tick(self) -> None:
        if not self.enabled:
            return
        now = self.now()
        self.truth_pub.publish(carma_msgs.SimVehicleTruth(
            header=header(now), vehicle_id=self.vehicle, latitude_deg=38.95, longitude_deg=-77.15,
            altitude_m=80.0, heading_deg=45.0, speed_mps=25.0, length_m=4.8, width_m=1.9))
        self.sur_pub.publish(carma_msgs.SimObjectList(
            header=header(now), vehicle_id=self.vehicle,
            objects=[carma_msgs.SimObject(id=11, x_m=35.0, y_m=0.2, vx_mps=-1.0, length_m=4.5, width_m=1.8,
                                          object_class=1)]))

    def stop(self) -> None:
        self.enabled = False

    def resume(self) -> None:
        self.enabled = True


def start_sim_bus(ctx: Context, vehicle: str) -> DeviceFeed:
    return ctx.add_node(SimBusFeed, "bus_feed", f"/{vehicle}/sim", {"vehicle": vehicle})


# ----------------------------------------------------------------------- rig
@dataclass
class Rig:
    ctx: Context
    driver: Driver
    feed: DeviceFeed
    statuses: list[Any]

    def __enter__(self) -> "Rig":
        return self

    def __exit__(self, *exc: Any) -> None:
        self.ctx.shutdown()  # frees the device (sockets, ports) for the next check

    def mine(self) -> list[Any]:
        return [s for s in self.statuses if s.name == self.driver.fqn]

    def last(self) -> Any:
        mine = self.mine()
        if not mine:
            raise AssertionError(f"{self.driver.fqn} published no DriverStatus on {DISCOVERY}")
        return mine[-1]


class _Listener(Node):
    def on_configure(self) -> None:
        self.create_subscription(carma_msgs.DriverStatus, DISCOVERY, self.params["sink"].append)


def make_rig(harness: DriverHarness, *, device_on: bool = True) -> Rig:
    ctx = Context.simulated(seed=7)
    statuses: list[Any] = []
    ctx.add_node(_Listener, "contract_listener", "/test", {"sink": statuses})
    feed = harness.start_device(ctx, VEHICLE)
    if not device_on:
        feed.stop()
    params = {"post_timeout_s": harness.post_timeout_s, **harness.params}
    cls = harness.load()
    driver = ctx.add_node(cls, harness.node_name, f"/{VEHICLE}/drivers", params)
    return Rig(ctx, driver, feed, statuses)


def _has_required_streams(driver: Driver) -> bool:
    return any(s.required for s in driver.declared_streams())


def _no_errors(rig: Rig) -> None:
    assert rig.ctx.callback_errors == [], rig.ctx.callback_errors
    assert rig.ctx.failures == [], rig.ctx.failures
    assert rig.driver.is_active


# ----------------------------------------------------------------------- checks
def check_registered_by_name(h: DriverHarness) -> None:
    cls = h.load()
    assert isinstance(cls, type) and issubclass(cls, Driver)
    assert isinstance((h.registry or default_registry()).available()[h.driver], str)


def check_status_published_at_1hz(h: DriverHarness) -> None:
    with make_rig(h) as rig:
        rig.ctx.spin_for(10.5)
        stamps = [s.header.stamp.sec + s.header.stamp.nanosec * 1e-9 for s in rig.mine()]
        steady = [t for t in stamps if t >= 2.0]
        assert 8 <= len(steady) <= 10, stamps
        gaps = [b - a for a, b in zip(stamps, stamps[1:])]
        assert max(gaps) <= 1.0 + 1e-6, gaps
        _no_errors(rig)


def check_post_runs_then_operational(h: DriverHarness) -> None:
    with make_rig(h) as rig:
        rig.ctx.spin_for(3.0)
        mine = rig.mine()
        assert mine[0].status == OFF and "POST" in mine[0].message, mine[0]
        assert rig.last().status == OPERATIONAL, rig.last()
        assert rig.last().message.startswith("POST passed"), rig.last().message


def check_capabilities_declared(h: DriverHarness) -> None:
    with make_rig(h) as rig:
        rig.ctx.spin_for(1.5)
        caps = set(rig.last().capabilities)
        assert caps == set(h.capabilities)
        assert caps <= KNOWN_CAPABILITIES


def check_get_status_matches_discovery(h: DriverHarness) -> None:
    with make_rig(h) as rig:
        rig.ctx.spin_for(2.5)
        client = rig.driver.create_client(carma_msgs.GetStatus, f"{rig.driver.fqn}/get_status")
        status = client.call(carma_msgs.GetStatus.Request()).status
        last = rig.last()
        assert (status.name, status.status, list(status.capabilities), list(status.api)) == \
            (last.name, last.status, list(last.capabilities), list(last.api))


def check_api_names_real_endpoints(h: DriverHarness) -> None:
    with make_rig(h) as rig:
        rig.ctx.spin_for(1.5)
        client = rig.driver.create_client(carma_msgs.GetDriverApi, f"{rig.driver.fqn}/get_api")
        api = list(client.call(carma_msgs.GetDriverApi.Request()).api)
        assert api and api == list(rig.last().api)
        entry = rig.ctx.graph.nodes[rig.driver.fqn]
        offered = set(entry.publishers) | set(entry.subscriptions) | set(entry.services)
        assert all(name.startswith(f"/{VEHICLE}/") for name in api), api
        assert set(api) <= offered, (api, offered)


def check_missing_device_is_reported_not_fatal(h: DriverHarness) -> None:
    with make_rig(h, device_on=False) as rig:
        rig.ctx.spin_for(h.post_timeout_s + 1.5)
        last = rig.last()
        if _has_required_streams(rig.driver):
            assert last.status == FAULT, last
            assert last.message.startswith("POST failed") and "no data on" in last.message, last.message
        else:
            assert last.status == OPERATIONAL, last
        _no_errors(rig)


def check_silent_device_faults_and_recovers(h: DriverHarness) -> None:
    with make_rig(h) as rig:
        rig.ctx.spin_for(3.0)
        assert rig.last().status == OPERATIONAL
        rig.feed.stop()
        rig.ctx.spin_for(2.0)
        assert rig.last().status == (FAULT if _has_required_streams(rig.driver) else OPERATIONAL), rig.last()
        rig.feed.resume()
        rig.ctx.spin_for(2.0)
        assert rig.last().status == OPERATIONAL, rig.last()
        _no_errors(rig)


def check_late_device_is_picked_up(h: DriverHarness) -> None:
    with make_rig(h, device_on=False) as rig:
        rig.ctx.spin_for(h.post_timeout_s + 1.0)
        rig.feed.resume()
        rig.ctx.spin_for(2.0)
        assert rig.last().status == OPERATIONAL, rig.last()


def check_deactivate_reports_off(h: DriverHarness) -> None:
    with make_rig(h) as rig:
        rig.ctx.spin_for(2.0)
        assert rig.driver.deactivate()
        rig.ctx.spin_for(0.5)
        assert rig.last().status == OFF and rig.last().message == "driver stopped"


def check_shutdown_is_idempotent(h: DriverHarness) -> None:
    with make_rig(h) as rig:
        rig.ctx.spin_for(1.0)
        rig.driver.shutdown()
        rig.driver.shutdown()
        rig.ctx.spin_for(1.0)
        assert rig.driver.state == "finalized"
        assert rig.ctx.callback_errors == []


CONTRACT_CHECKS: list[Callable[[DriverHarness], None]] = [
    check_registered_by_name,
    check_status_published_at_1hz,
    check_post_runs_then_operational,
    check_capabilities_declared,
    check_get_status_matches_discovery,
    check_api_names_real_endpoints,
    check_missing_device_is_reported_not_fatal,
    check_silent_device_faults_and_recovers,
    check_late_device_is_picked_up,
    check_deactivate_reports_off,
    check_shutdown_is_idempotent,
]
