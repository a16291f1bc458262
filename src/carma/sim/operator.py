"""The simulated operator: the person at the Operator UI who presses "CAV Guidance".

It uses only the platform's public services, as the UI does: at ``engage_at_s`` it asks
``/<vehicle>/guidance/engage`` and retries every ``retry_period_s`` until guidance
reports ENGAGED (drivers may still be starting, the route may not have started yet).
Optional ``disengage_at_s`` presses the button again.

Once guidance has been ENGAGED and then leaves ENGAGED (the driver overrode, guidance
disengaged on a fault or at the route's end), the operator does not press engage again
unless the scenario says so (``reengage: true``): a disengagement is a finding of the run,
not something the simulated operator quietly undoes.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from carma.core.node import Node
from carma.msgs import carma_msgs, topics

__all__ = ["SimOperatorNode", "OperatorParams"]


@dataclass
class OperatorParams:
    engage_at_s: float | None = field(default=1.0, metadata={"min": 0.0, "unit": "s"})
    disengage_at_s: float | None = field(default=None, metadata={"min": 0.0, "unit": "s"})
    retry_period_s: float = field(default=1.0, metadata={"min": 0.05, "unit": "s"})
    plugins_off: list[str] = field(default_factory=list, metadata={"help": "plug-ins the operator deactivates"})
    plugins_on: list[str] = field(default_factory=list, metadata={
        "help": "plug-ins the operator activates (those that start deactivated, e.g. Platooning)"})
    reengage: bool = field(default=False, metadata={
        "help": "press engage again after guidance disengaged (default: stay disengaged)"})


class SimOperatorNode(Node):
    """``operator`` in ``/<vehicle>/ui``."""

    Params = OperatorParams

    def on_configure(self) -> None:
        vehicle = self.require_vehicle()
        self.guidance_state = ""
        self.engaged_at_s: float | None = None
        self.requests = 0
        self.last_answer = ""
        self.disengagements = 0
        self._was_engaged = False
        # engage_at_s and disengage_at_s count from here (the session sets it to the run's
        # start; on the wall clock now() is Unix time)
        self.time_origin_s = self.now()
        self._deactivated_plugins: set[str] = set()
        self._activated_plugins: set[str] = set()
        self.engage_client = self.create_client(carma_msgs.SetGuidanceEngaged, f"/{vehicle}/guidance/engage")
        self.plugin_client = self.create_client(carma_msgs.SetPluginActivation,
                                                f"/{vehicle}/guidance/set_plugin_activation")
        self.create_subscription(carma_msgs.GuidanceState, topics.GUIDANCE_STATE.under(vehicle), self._on_state)
        self.create_timer(self.params.retry_period_s, self._tick)

    def _on_state(self, msg) -> None:
        self.guidance_state = msg.state_name
        engaged = msg.state_name == "ENGAGED"
        if engaged and self.engaged_at_s is None:
            self.engaged_at_s = self.now() - self.time_origin_s
        if self._was_engaged and not engaged:
            self.disengagements += 1
        self._was_engaged = engaged

    @property
    def wants_engaged(self) -> bool:
        """Whether the operator still asks for engagement (not after a disengagement,
        unless ``reengage``)."""
        return self.disengagements == 0 or self.params.reengage

    def _tick(self) -> None:
        p, now = self.params, self.now() - self.time_origin_s
        for name in p.plugins_off:
            if name not in self._deactivated_plugins and self.plugin_client.service_is_ready():
                self._deactivated_plugins.add(name)
                self.plugin_client.call_async(carma_msgs.SetPluginActivation.Request(name=name, activated=False))
        for name in p.plugins_on:
            if name not in self._activated_plugins and self.plugin_client.service_is_ready():
                self._activated_plugins.add(name)
                self.plugin_client.call_async(carma_msgs.SetPluginActivation.Request(name=name, activated=True))
        if p.disengage_at_s is not None and now >= p.disengage_at_s:
            if self.guidance_state == "ENGAGED":
                self._press(False)
            return
        if (p.engage_at_s is not None and now >= p.engage_at_s and self.guidance_state != "ENGAGED"
                and self.wants_engaged):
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
