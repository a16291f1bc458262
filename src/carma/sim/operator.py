"""The simulated operator: the person at the Operator UI who presses "CAV Guidance".

It uses only the platform's public services, as the UI does: at ``engage_at_s`` it asks
``/<vehicle>/guidance/engage`` and retries every ``retry_period_s`` until guidance
reports ENGAGED (drivers may still be starting, the route may not have started yet).
Optional ``disengage_at_s`` presses the button again.

Once guidance has been ENGAGED and then leaves ENGAGED (the driver overrode, guidance
disengaged on a fault or at the route's end), the operator does not press engage again
unless the scenario says so (``reengage: true``): a disengagement is a finding of the run,
not something the simulated operator quietly undoes.

``speed_limits`` is the operator's speed-limit schedule: at each ``at_s`` (counting from
the same time origin as ``engage_at_s``) the operator publishes an OperatorSpeedLimit on
``/<vehicle>/ui/speed_limit``, as the UI's speed-limit control would: ``speed_mps`` the
limit (null clears it), ``accel_mps2`` / ``decel_mps2`` the rates to reach it (0 or
missing: the vehicle's own).  Guidance keeps the latest and Cruising plans within it.
A scenario's ``speed_disturbance`` on a CARMA vehicle becomes such a schedule
(:mod:`carma.sim.scenario`).

``plugins_on`` / ``plugins_off`` are the plug-ins the operator turns on or off at the start
(Platooning starts off); ``plugin_changes`` toggles plug-ins during the run, e.g. a platoon
member whose operator turns Platooning off leaves the platoon.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from carma import msgs
from carma.core.node import Node
from carma.msgs import carma_msgs, topics

__all__ = ["SimOperatorNode", "OperatorParams", "PluginChange", "SpeedLimitEntry"]


@dataclass(frozen=True)
class SpeedLimitEntry:
    """One step of the operator's speed-limit schedule."""

    at_s: float = field(metadata={"min": 0.0, "unit": "s", "help": "from the operator's time origin"})
    speed_mps: float | None = field(default=None, metadata={"min": 0.0, "unit": "m/s",
                                                            "help": "the limit; null clears it"})
    accel_mps2: float = field(default=0.0, metadata={"min": 0.0, "unit": "m/s^2",
                                                     "help": "rate for speeding up to it; 0 = the vehicle's"})
    decel_mps2: float = field(default=0.0, metadata={"min": 0.0, "unit": "m/s^2",
                                                     "help": "rate for slowing down to it; 0 = the vehicle's"})

    def __post_init__(self) -> None:
        for name in ("at_s", "speed_mps", "accel_mps2", "decel_mps2"):
            value = getattr(self, name)
            if value is not None and not math.isfinite(value):
                raise ValueError(f"{name} must be finite, got {value!r}")
        if self.speed_mps is None and (self.accel_mps2 or self.decel_mps2):
            raise ValueError("a clear (speed_mps null) takes no accel_mps2 / decel_mps2: the return to the "
                             "route's limits uses the accel of the limit in force")


@dataclass(frozen=True)
class PluginChange:
    """One plug-in (de)activation the operator makes during the run (the UI's plug-in toggle)."""

    at_s: float = field(metadata={"min": 0.0, "unit": "s", "help": "from the operator's time origin"})
    plugin: str = field(default="", metadata={"help": "the plug-in's name"})
    active: bool = field(default=False, metadata={"help": "true activates, false deactivates"})

    def __post_init__(self) -> None:
        if not math.isfinite(self.at_s):
            raise ValueError(f"at_s must be finite, got {self.at_s!r}")
        if not isinstance(self.plugin, str) or not self.plugin:
            raise ValueError("plugin must name a plug-in")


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
    speed_limits: list[SpeedLimitEntry] = field(default_factory=list, metadata={
        "help": "the operator's speed-limit schedule (published on ui/speed_limit at each at_s)"})
    plugin_changes: list[PluginChange] = field(default_factory=list, metadata={
        "help": "plug-ins the operator (de)activates during the run: [{at_s, plugin, active}], each at the "
                "first operator tick at or after at_s (e.g. a platoon member leaving)"})

    def __post_init__(self) -> None:
        self.speed_limits = sorted(self.speed_limits, key=lambda e: e.at_s)
        for first, second in zip(self.speed_limits, self.speed_limits[1:]):
            if second.at_s == first.at_s:
                raise ValueError(f"two speed_limits entries at {first.at_s} s: one limit at a time")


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
        self.speed_limits_sent: list[tuple[float, SpeedLimitEntry]] = []  # (time from the origin, entry)
        self._next_limit = 0
        self._limit_timer = None
        self.speed_limit_pub = self.create_publisher(carma_msgs.OperatorSpeedLimit,
                                                     topics.OPERATOR_SPEED_LIMIT.under(vehicle))
        # engage_at_s, disengage_at_s and speed_limits count from here (the session sets it to
        # the run's start; on the wall clock now() is Unix time)
        self.time_origin_s = self.now()
        self._deactivated_plugins: set[str] = set()
        self._activated_plugins: set[str] = set()
        self._changes_made: set[int] = set()
        self.engage_client = self.create_client(carma_msgs.SetGuidanceEngaged, f"/{vehicle}/guidance/engage")
        self.plugin_client = self.create_client(carma_msgs.SetPluginActivation,
                                                f"/{vehicle}/guidance/set_plugin_activation")
        self.create_subscription(carma_msgs.GuidanceState, topics.GUIDANCE_STATE.under(vehicle), self._on_state)
        self.create_timer(self.params.retry_period_s, self._tick)

    @property
    def time_origin_s(self) -> float:
        """Where the schedule's times count from [s, context clock]; setting it re-arms the
        speed-limit schedule from the next entry not yet published."""
        return self._time_origin_s

    @time_origin_s.setter
    def time_origin_s(self, value: float) -> None:
        self._time_origin_s = float(value)
        self._arm_speed_limit()

    def _arm_speed_limit(self) -> None:
        if self._limit_timer is not None:
            self._limit_timer.cancel()
            self._limit_timer = None
        if self._next_limit < len(self.params.speed_limits):
            due = self._time_origin_s + self.params.speed_limits[self._next_limit].at_s
            self._limit_timer = self.call_later(max(due - self.now(), 0.0), self._publish_speed_limit)

    def _publish_speed_limit(self) -> None:
        self._limit_timer = None
        entry = self.params.speed_limits[self._next_limit]
        self._next_limit += 1
        active = entry.speed_mps is not None
        self.speed_limit_pub.publish(carma_msgs.OperatorSpeedLimit(
            header=msgs.header(self.now()), active=active, speed_mps=entry.speed_mps if active else 0.0,
            accel_mps2=entry.accel_mps2, decel_mps2=entry.decel_mps2, source=self.fqn))
        self.speed_limits_sent.append((self.now() - self._time_origin_s, entry))
        self.log.info(f"speed limit {entry.speed_mps:.2f} m/s (accel {entry.accel_mps2:g}, decel "
                      f"{entry.decel_mps2:g} m/s^2)" if active else "speed limit cleared")
        self._arm_speed_limit()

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
        for index, change in enumerate(p.plugin_changes):
            if index not in self._changes_made and now >= change.at_s - 1e-9 and self.plugin_client.service_is_ready():
                self._changes_made.add(index)
                self.plugin_client.call_async(carma_msgs.SetPluginActivation.Request(name=change.plugin,
                                                                                     activated=change.active))
                self.log.info(f"{'activated' if change.active else 'deactivated'} plug-in {change.plugin}")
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
