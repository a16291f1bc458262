"""A socket-based test driver, to show the contract suite fits real (non-simulated) drivers.

``LoopbackLineDriver`` reads newline-free ASCII datagrams ("speed=<m/s>") from a UDP port
on 127.0.0.1, the way an OBU or an NMEA-over-UDP receiver driver reads its device, and
publishes them as std_msgs/Float64 on ``loopback/speed``.  Only used by the tests.
"""

from __future__ import annotations

import socket
from dataclasses import dataclass

from carma.drivers.base import Driver, DriverParams
from carma.drivers.errors import DeviceError
from carma.drivers.health import StreamSpec
from carma.msgs import std_msgs


def free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@dataclass
class LoopbackParams(DriverParams):
    port: int = 0


class LoopbackLineDriver(Driver):
    Params = LoopbackParams
    capabilities = ("can",)
    streams = (StreamSpec("udp", expected_rate_hz=10.0),)

    def setup_device(self) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.setblocking(False)
        self.pub = self.create_api_publisher(std_msgs.Float64, "loopback/speed")
        self.create_device_poll(0.02, self.poll, stream="udp")

    def post_device(self) -> str:
        try:
            self.sock.bind(("127.0.0.1", self.params.port))
        except OSError as exc:
            raise DeviceError(f"cannot bind udp 127.0.0.1:{self.params.port}: {exc.strerror}") from exc
        return f"listening on udp 127.0.0.1:{self.params.port}"

    def poll(self) -> int:
        count = 0
        while True:
            try:
                data = self.sock.recv(2048)
            except BlockingIOError:
                return count
            key, _, value = data.decode("ascii", "replace").partition("=")
            if key != "speed":
                raise DeviceError(f"unexpected datagram {data[:20]!r}")
            self.pub.publish(std_msgs.Float64(data=float(value)))
            count += 1

    def teardown_device(self) -> None:
        self.sock.close()
