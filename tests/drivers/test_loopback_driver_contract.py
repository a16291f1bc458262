"""The contract suite also runs socket-based drivers: a UDP loopback driver passes it."""

from __future__ import annotations

import socket
from importlib.metadata import EntryPoint

import pytest

from carma.core import Context
from carma.core.node import Node
from carma.drivers.registry import DriverRegistry
from driver_contract import CONTRACT_CHECKS, DriverHarness
from loopback_driver import free_udp_port

PORT = free_udp_port()


class UdpDevice(Node):
    """Sends a datagram every 0.1 s of the context clock to the driver's port."""

    def on_configure(self) -> None:
        self.enabled = True
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.create_timer(0.1, self.tick)

    def tick(self) -> None:
        if self.enabled:
            self.sock.sendto(b"speed=12.5", ("127.0.0.1", PORT))

    def on_shutdown(self) -> None:
        self.sock.close()

    def stop(self) -> None:
        self.enabled = False

    def resume(self) -> None:
        self.enabled = True


def start_udp_device(ctx: Context, vehicle: str) -> UdpDevice:
    return ctx.add_node(UdpDevice, "udp_device", "/test")


REGISTRY = DriverRegistry(entry_points=[EntryPoint("loopback_udp", "loopback_driver:LoopbackLineDriver",
                                                   "carma.drivers")])
HARNESS = DriverHarness("loopback_udp", "loopback_udp", "loopback", frozenset({"can"}), start_udp_device,
                        {"port": PORT}, registry=REGISTRY)


@pytest.mark.parametrize("check", CONTRACT_CHECKS, ids=lambda c: c.__name__.removeprefix("check_"))
def test_loopback_driver_contract(check) -> None:
    check(HARNESS)
