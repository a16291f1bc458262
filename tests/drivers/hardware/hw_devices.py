"""Protocol peers for the hardware driver tests: each plays a device on this machine.

* :class:`CanDevice` -- an ECU on a python-can ``virtual`` bus sending DBC frames that
  cantools encodes, at each message's DBC cycle time, on the context's clock (so a
  simulated-clock test is deterministic); ``extra`` frames (a bad DLC, an unknown id) can
  be injected.
* :class:`UdpDevice` -- datagrams to a driver's UDP port on 127.0.0.1 (an NMEA stream, an
  OBU's forwarded frames) from a callable producing the datagrams of one tick.
"""

from __future__ import annotations

import itertools
import socket
from typing import Any, Callable

import can
import cantools

from carma.core import Context
from carma.core.node import Node
from carma.drivers.hardware.common import resolve_config_path

DEMO_POWERTRAIN_DBC = "carma_demo_sedan/powertrain.dbc"
DEMO_RADAR_DBC = "carma_demo_sedan/radar.dbc"

_channels = itertools.count(1)


def fresh_channel(prefix: str) -> str:
    """A virtual-bus channel name no other test uses (virtual buses are process-wide)."""
    return f"{prefix}_{next(_channels)}"


def load(dbc: str) -> Any:
    return cantools.database.load_file(str(resolve_config_path(dbc, "test")))


def free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class CanDevice(Node):
    """Sends ``signals()[message]`` for every message in ``messages`` at its cycle time."""

    def on_configure(self) -> None:
        p = self.params
        self.enabled = True
        self.db = load(p["dbc"])
        self.bus = can.Bus(interface=p.get("interface", "virtual"), channel=p["channel"], receive_own_messages=False)
        self.values: Callable[[str, float], dict[str, Any] | None] = p["values"]
        self.received: list[can.Message] = []
        self.sent = 0
        for name in p["messages"]:
            message = self.db.get_message_by_name(name)
            period = message.cycle_time / 1000.0
            self.create_timer(period, lambda m=message: self._send(m))
        self.create_timer(0.005, self._read)

    def _send(self, message: Any) -> None:
        if not self.enabled:
            return
        values = self.values(message.name, self.now())
        if values is None:
            return
        self.send_raw(message.frame_id, message.encode(values), extended=message.is_extended_frame)

    def send_raw(self, frame_id: int, data: bytes, extended: bool = False) -> None:
        self.bus.send(can.Message(arbitration_id=frame_id, data=data, is_extended_id=extended))
        self.sent += 1

    def _read(self) -> None:
        while (frame := self.bus.recv(timeout=0.0)) is not None:
            self.received.append(frame)

    def decoded(self, name: str) -> list[dict[str, Any]]:
        message = self.db.get_message_by_name(name)
        return [message.decode(f.data, decode_choices=False) for f in self.received
                if f.arbitration_id == message.frame_id]

    def on_shutdown(self) -> None:
        self.bus.shutdown()

    def stop(self) -> None:
        self.enabled = False

    def resume(self) -> None:
        self.enabled = True


def start_can_device(ctx: Context, *, dbc: str, channel: str, messages: list[str],
                     values: Callable[[str, float], dict[str, Any] | None], name: str = "ecu",
                     interface: str = "virtual") -> CanDevice:
    return ctx.add_node(CanDevice, name, "/test", {"dbc": dbc, "channel": channel, "messages": messages,
                                                   "values": values, "interface": interface})


class UdpDevice(Node):
    """Every ``period_s`` sends ``datagrams(now)`` to 127.0.0.1:``port``; keeps what comes back."""

    def on_configure(self) -> None:
        p = self.params
        self.enabled = True
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", p.get("listen_port", 0)))
        self.sock.setblocking(False)
        self.port = p["port"]
        self.datagrams: Callable[[float], list[bytes]] = p["datagrams"]
        self.received: list[bytes] = []
        self.create_timer(p.get("period_s", 0.1), self._tick)
        self.create_timer(0.01, self._read)

    @property
    def address(self) -> tuple[str, int]:
        return self.sock.getsockname()

    def _tick(self) -> None:
        if self.enabled:
            for datagram in self.datagrams(self.now()):
                self.send(datagram)

    def send(self, datagram: bytes) -> None:
        self.sock.sendto(datagram, ("127.0.0.1", self.port))

    def _read(self) -> None:
        while True:
            try:
                self.received.append(self.sock.recv(65535))
            except BlockingIOError:
                return

    def on_shutdown(self) -> None:
        self.sock.close()

    def stop(self) -> None:
        self.enabled = False

    def resume(self) -> None:
        self.enabled = True


def demo_driver_params(section: str, **bus: Any) -> dict[str, Any]:
    """The params of driver ``section`` in the shipped carma_demo_sedan stack, with its CAN bus
    replaced by ``bus`` (e.g. ``interface="virtual", channel=...``): the tests run the example's
    own signal maps."""
    import copy

    from carma.core.params import load_yaml

    stack = load_yaml(resolve_config_path("carma_demo_sedan/stack.yaml", "test"))
    params = copy.deepcopy(stack["drivers"][section].get("params", {}))
    if bus:
        params["bus"] = dict(bus)
    return params
