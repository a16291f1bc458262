"""Two small demo nodes for launch files and tutorials: a talker that publishes its count
and answers ``~/get_status``, and a listener that counts what it hears."""

from __future__ import annotations

from dataclasses import dataclass, field

from carma import msgs
from carma.core.node import Node
from carma.msgs import carma_msgs


class Talker(Node):
    @dataclass
    class Params:
        period_s: float = field(default=0.1, metadata={"min": 1e-4, "unit": "s"})
        topic: str = "chatter"

    def on_configure(self) -> None:
        self.count = 0
        self.pub = self.create_publisher(carma_msgs.Log, self.params.topic)
        self.create_timer(self.params.period_s, self.tick)
        self.create_service(carma_msgs.GetStatus, "~/get_status", self.get_status)

    def tick(self) -> None:
        self.count += 1
        self.pub.publish(carma_msgs.Log(stamp=msgs.stamp(self.now()), level=20, name=self.fqn,
                                        msg=f"hello {self.count}"))

    def get_status(self, request):
        return carma_msgs.GetStatus.Response(status=carma_msgs.DriverStatus(
            header=msgs.header(self.now()), name=self.fqn, status=carma_msgs.DriverStatus.OPERATIONAL,
            message=f"published {self.count}"))

    def summary(self) -> dict:
        return {"published": self.count}


class Listener(Node):
    @dataclass
    class Params:
        topic: str = "chatter"

    def on_configure(self) -> None:
        self.count = 0
        self.last = ""
        self.create_subscription(carma_msgs.Log, self.params.topic, self.on_message)

    def on_message(self, msg) -> None:
        self.count += 1
        self.last = msg.msg

    def summary(self) -> dict:
        return {"received": self.count, "last": self.last}
