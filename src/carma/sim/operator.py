"""The simulated operator: the person at the Operator UI who presses "CAV Guidance".

It uses only the platform's public services, as the UI does: at ``engage_at_s`` it asks
``/<vehicle>/guidance/engage`` and retries every ``retry_period_s`` until guidance
reports ENGAGED (drivers may still be starting, the route may not have started yet).
Optional ``disengage_at_s`` presses the button again.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from carma.core.node import Node
from carma.msgs import carma_msgs

__all__ = ["SimOperatorNode", "OperatorParams"]


@dataclass
class OperatorParams:
    engage_at_s: float | None = field(default=1.0, metadata={"min": 0.0, "unit": "s"})
    disengage_at_s: float | None = field(default=None, metadata={"min": 0.0, "unit": "s"})
    retry_period_s: float = field(default=1.0, metadata={"min": 0.05, "unit": "s"})
    plugins_off: list[str] = field(default_factory=list, metadata={"help": "plug-ins the operator deactivates"})


class SimOperatorNode(Node):
    """``operator`` in ``/<vehicle>/ui``."""

    Params = OperatorParams

    def on_configure(self) -> None:
        vehicle = self.namespace.strip("/").split("/")[0]
        self.vehicle_id = vehicle
        self.guidance_state = ""
        self.engaged_at_s: float | None = None
        self.requests = 0
        self.last_answer = ""
        self._deactivated_plugins: set[str] = set()
        self.engage_client = self.create_client(carma_msgs.SetGuidanceEngaged, f"/{vehicle}/guidance/engage")
        self.plugin_client = self.create_client(carma_msgs.SetPluginActivation,
                                                f"/{vehicle}/guidance/set_plugin_activation")
        self.create_subscription(carma_msgs.GuidanceState, f"/{vehicle}/guidance/state", self._on_state)
        self.create_timer(self.params.retry_period_s, self._tick)

    def _on_state(self, msg) -> None:
        self.guidance_state = msg.state_name
        if msg.state_name == "ENGAGED" and self.engaged_at_s is None:
            self.engaged_at_s = self.now()

    def _tick(self) -> None:
        p, now = self.params, self.now()
        for name in p.plugins_off:
            if name not in self._deactivated_plugins and self.plugin_client.service_is_ready():
                self._deactivated_plugins.add(name)
                self.plugin_client.call_async(carma_msgs.SetPluginActivation.Request(name=name, activated=False))
        if p.disengage_at_s is not None and now >= p.disengage_at_s:
            if self.guidance_state == "ENGAGED":
                self._press(False)
            return
        if p.engage_at_s is not None and now >= p.engage_at_s and self.guidance_state != "ENGAGED":
            self._press(True)

    def _press(self, engage: bool) -> None:
        if not self.engage_client.service_is_ready():
            return
        self.requests += 1
        future = self.engage_client.call_async(carma_msgs.SetGuidanceEngaged.Request(engage=engage), timeout_s=1.0)
        future.add_done_callback(self._answered)

    def _answered(self, future) -> None:
        error = future.exception()
        self.last_answer = str(error) if error else future.result().message
