"""The interface manager node: ``/<vehicle>/interface_manager``.

* listens to ``/<vehicle>/drivers/discovery`` (DriverStatus from every driver);
* after ``driver_wait_time_s`` without a new driver, publishes DRIVERS_READY or
  NOT_READY on ``/<vehicle>/system_alert``, then keeps monitoring and raises WARNING and
  CAUTION alerts; a lost critical capability is a WARNING (it recovers), FATAL is kept
  for a critical capability still missing ``give_up_after_s`` after the wait (see
  :mod:`carma.interface_manager.monitor`);
* publishes ``carma_msgs/SystemCapability`` on ``~/capabilities``
  (``/<vehicle>/interface_manager/capabilities``) whenever it changes and every
  ``capability_period_s``, from the capability model
  (:mod:`carma.interface_manager.capability`); the position capability is bridged while
  ``/<vehicle>/environment/host_state`` is fresh and valid;
* re-announces the current readiness every ``state_alert_period_s`` so nodes that start
  late (or in another process) learn it;
* answers ``~/get_drivers_with_capability`` (GetDriversWithCapability) so upper layers
  connect to the drivers directly, and then stays out of the data path.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from carma.core.node import Node
from carma.interface_manager.capability import (
    SYSTEM_CAPABILITIES,
    CapabilityModel,
    CapabilitySnapshot,
    parse_system_capabilities,
)
from carma.interface_manager.health import CapabilitySpec, parse_capability_table
from carma.interface_manager.monitor import Alert, AlertType, InterfaceMonitor
from carma.msgs import carma_msgs, header, topics

__all__ = ["InterfaceManagerNode", "InterfaceManagerParams"]


@dataclass
class InterfaceManagerParams:
    driver_wait_time_s: float = field(default=2.0, metadata={
        "min": 0.0, "unit": "s", "help": "wait after the last new driver before judging readiness (20 s in v2)"})
    check_period_s: float = field(default=0.1, metadata={"min": 0.01, "unit": "s"})
    state_alert_period_s: float = field(default=2.0, metadata={
        "min": 0.0, "unit": "s", "help": "re-announce the readiness state this often (0 = never)"})
    expected_drivers: list[str] = field(default_factory=list, metadata={
        "help": "fully qualified driver names; those never heard are named in NOT_READY"})
    capabilities: dict[str, dict[str, Any]] = field(default_factory=dict, metadata={
        "help": "overrides of the health table: capability -> {critical, expected_status_rate_hz, "
                "silence_periods, accept_degraded}"})
    give_up_after_s: float = field(default=30.0, metadata={
        "min": 0.0, "unit": "s", "help": "a critical capability still missing this long after the wait is FATAL "
                                         "(0 = never give up)"})
    system_capabilities: dict[str, dict[str, Any]] = field(default_factory=dict, metadata={
        "help": "overrides of the capability model: capability -> {categories, accept_degraded, missing}"})
    capability_period_s: float = field(default=1.0, metadata={
        "min": 0.01, "unit": "s", "help": "republish SystemCapability this often (and on every change)"})
    host_state_timeout_s: float = field(default=0.5, metadata={
        "min": 0.0, "unit": "s", "help": "host state older than this does not bridge a position outage"})
    discovery_topic: str = field(default="", metadata={"help": "empty: the topic table's (carma.msgs.topics)"})
    alert_topic: str = field(default="", metadata={"help": "empty: the topic table's (carma.msgs.topics)"})
    capability_topic: str = field(default="", metadata={"help": "empty: the topic table's (carma.msgs.topics)"})
    host_state_topic: str = field(default="", metadata={"help": "empty: the topic table's (carma.msgs.topics)"})


class InterfaceManagerNode(Node):
    """Run as ``ctx.add_node(InterfaceManagerNode, "interface_manager", namespace="/veh1")``."""

    Params = InterfaceManagerParams

    @property
    def monitor(self) -> InterfaceMonitor:
        return self._monitor

    @property
    def capability_table(self) -> dict[str, CapabilitySpec]:
        return dict(self._table)

    def on_configure(self) -> None:
        p = self.params
        self._table = parse_capability_table(p.capabilities)
        self._monitor = InterfaceMonitor(p.driver_wait_time_s, self._table, p.expected_drivers,
                                         give_up_after_s=p.give_up_after_s)
        self._model = CapabilityModel(parse_system_capabilities(p.system_capabilities))
        self._snapshot: CapabilitySnapshot | None = None
        self._host_seen_s = -float("inf")      # last host state
        self._host_valid = False               # ... and whether its position was valid
        ns = self.vehicle_ns
        self._alert_pub = self.create_publisher(carma_msgs.SystemAlert, topics.resolve(topics.SYSTEM_ALERT, ns,
                                                                                       p.alert_topic))
        self._capability_pub = self.create_publisher(carma_msgs.SystemCapability,
                                                     topics.resolve(topics.CAPABILITIES, ns, p.capability_topic))
        self.create_subscription(carma_msgs.HostState, topics.resolve(topics.HOST_STATE, ns, p.host_state_topic),
                                 self._on_host_state)
        self.create_timer(p.capability_period_s, self._publish_capabilities)
        self.create_subscription(carma_msgs.DriverStatus, topics.resolve(topics.DRIVER_DISCOVERY, ns, p.discovery_topic),
                                 self._on_status)
        self.create_service(carma_msgs.GetDriversWithCapability, "~/get_drivers_with_capability",
                            self._handle_query)
        self.create_timer(p.check_period_s, self._tick)
        if p.state_alert_period_s > 0.0:
            self.create_timer(p.state_alert_period_s, self._announce_state)

    def on_activate(self) -> None:
        self._monitor.start(self.now())
        self.log.info(f"waiting {self.params.driver_wait_time_s:g} s for drivers; critical capabilities: "
                      f"{', '.join(self._monitor.critical_capabilities)}")

    @property
    def capabilities(self) -> CapabilitySnapshot:
        """The capability model's view now."""
        return self._model.evaluate(self._monitor.drivers(), self._bridge())

    # -------------------------------------------------------------- handlers
    def _on_host_state(self, msg: Any) -> None:
        self._host_seen_s = self.now()
        self._host_valid = bool(msg.position_valid)

    def _on_status(self, msg: Any) -> None:
        known = self._monitor.driver(msg.name) is not None
        alerts = self._monitor.on_status(msg.name, int(msg.status), list(msg.capabilities), list(msg.api),
                                         msg.message, self.now())
        if not known and msg.name:
            self.log.info(f"discovered driver {msg.name} ({', '.join(msg.capabilities) or 'no capabilities'})")
        self._raise(alerts)
        self._check_capabilities()

    def _tick(self) -> None:
        self._raise(self._monitor.tick(self.now()))
        self._check_capabilities()

    def _bridge(self) -> tuple[bool, str]:
        if self.now() - self._host_seen_s > self.params.host_state_timeout_s:
            return False, ""
        if self._host_valid:
            return True, ""
        return False, "host state position invalid (dead reckoning exhausted)"

    def _check_capabilities(self) -> None:
        snapshot = self.capabilities
        previous = self._snapshot
        if previous is not None and previous.key() == snapshot.key():
            return
        self._snapshot = snapshot
        if previous is not None:
            for name in SYSTEM_CAPABILITIES:
                if previous[name] != snapshot[name]:
                    why = next((r for r in snapshot.reasons if r.startswith(name)), "")
                    self.log.info(f"capability {name} {'available' if snapshot[name] else 'lost'}"
                                  + (f" ({why})" if why else ""))
        self._publish_capabilities()

    def _publish_capabilities(self) -> None:
        snapshot = self._snapshot if self._snapshot is not None else self.capabilities
        self._snapshot = snapshot
        self._capability_pub.publish(carma_msgs.SystemCapability(
            header=header(self.now()), reasons=list(snapshot.reasons),
            **{name: bool(snapshot[name]) for name in SYSTEM_CAPABILITIES}))

    def _announce_state(self) -> None:
        alert = self._monitor.state_alert()
        if alert is not None:
            self._publish(alert)

    def _handle_query(self, request: Any) -> Any:
        records = self._monitor.drivers_with_capability(request.capability)
        api: list[str] = []
        for record in records:
            api.extend(a for a in record.api if a not in api)
        return carma_msgs.GetDriversWithCapability.Response(driver_names=[r.name for r in records], api=api)

    # -------------------------------------------------------------- internals
    def _raise(self, alerts: list[Alert]) -> None:
        for alert in alerts:
            log = {AlertType.FATAL: self.log.fatal, AlertType.NOT_READY: self.log.error,
                   AlertType.WARNING: self.log.warn}.get(alert.type, self.log.info)
            log(f"{alert.type.name}: {alert.description}")
            self._publish(alert)

    def _publish(self, alert: Alert) -> None:
        self._alert_pub.publish(carma_msgs.SystemAlert(
            header=header(self.now()), type=int(alert.type), source=self.fqn, description=alert.description,
        ))
