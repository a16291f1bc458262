"""The driver contract, with the policy in the base class.

Every driver -- simulated or real -- is a :class:`Driver`.  The base does everything the
contract requires, identically for all drivers:

* publishes ``carma_msgs/DriverStatus`` on ``/<vehicle>/drivers/discovery`` every
  ``status_period_s`` (1 Hz) and at once whenever the status changes;
* answers ``~/get_status`` (GetStatus) and ``~/get_api`` (GetDriverApi);
* runs the power-on self-test when activated: status OFF while it runs, then the result
  of :meth:`Driver.post_device` plus the first arrival of every required device stream
  within ``post_timeout_s``;
* derives health from the freshness of the declared device streams
  (:mod:`carma.drivers.health`), so a device that goes silent is reported FAULT and one
  that comes back recovers;
* never lets a device problem escape: a :class:`~carma.drivers.errors.DeviceError` (or
  any exception) in device I/O becomes a FAULT status and a log line, and the rest of
  the platform keeps running.

A driver writes only its device I/O::

    class MyGnss(Driver):
        capabilities = ("position",)
        streams = (StreamSpec("nmea", expected_rate_hz=10.0),)

        def setup_device(self):
            self.fix_pub = self.create_api_publisher(carma_msgs.GnssFix, "gnss/fix")
            ...  # open the serial port / socket, subscribe the simulated bus

        def post_device(self) -> str:
            return "serial port /dev/ttyUSB0 open"      # or raise DeviceError(...)

and reports device data through :meth:`Driver.create_device_subscription` (a device-bus
topic), :meth:`Driver.create_device_poll` (a non-blocking socket, serial port or CAN
bus read on a timer) or :meth:`Driver.device_data` directly.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Callable, ClassVar

import numpy as np

from carma.core.errors import ConfigError
from carma.core.node import Node
from carma.drivers.errors import DeviceError
from carma.drivers.health import DriverState, HealthMonitor, HealthReport, PostPhase, StreamSpec
from carma.msgs import carma_msgs, header

__all__ = ["Driver", "DriverParams"]


@dataclass
class DriverParams:
    """Parameters every driver has.  Driver-specific ``Params`` subclass this."""

    post_timeout_s: float = field(default=3.0, metadata={"min": 0.0, "unit": "s",
                                  "help": "time for every required device stream to deliver once"})
    status_period_s: float = field(default=1.0, metadata={"min": 0.01, "unit": "s",
                                   "help": "DriverStatus publishing period (1 Hz in CARMA v2)"})
    health_check_period_s: float = field(default=0.1, metadata={"min": 0.01, "unit": "s",
                                         "help": "how often status changes are looked for"})
    vehicle_id: str = field(default="", metadata={"help": "default: first segment of the namespace"})
    discovery_topic: str = field(default="", metadata={"help": "default: /<vehicle_id>/drivers/discovery"})
    seed: int | None = field(default=None, metadata={
        "help": "noise seed; default: derived from the context seed and the node name"})


class Driver(Node):
    """Base class of every driver; see the module docstring for the contract."""

    Params: ClassVar[type] = DriverParams
    #: Capability categories (``position``, ``can``, ``lon_controller``, ``lat_controller``,
    #: ``sensor``, ``comms`` (with ``dsrc`` or ``cellular``), ``lightbar`` ...).
    capabilities: ClassVar[tuple[str, ...]] = ()
    #: Declared device streams; health is derived from their freshness.
    streams: ClassVar[tuple[StreamSpec, ...]] = ()

    # ----------------------------------------------------------- device hooks
    def setup_device(self) -> None:
        """Create device-side entities (API publishers, bus subscriptions, sockets)."""

    def post_device(self) -> str:
        """Probe the device; return a one-line result or raise DeviceError.  Default: no probe."""
        return "no device probe; health from data"

    def teardown_device(self) -> None:
        """Close what :meth:`setup_device` opened (sockets, files)."""

    def declared_streams(self) -> tuple[StreamSpec, ...]:
        """The streams to monitor; override when they depend on parameters."""
        return self.streams

    # ---------------------------------------------------- helpers for drivers
    @property
    def noise_rng(self) -> np.random.Generator:
        """The driver's random generator, seeded from the ``seed`` parameter."""
        return self._rng

    def create_api_publisher(self, msg_type: type, topic: str) -> Any:
        """A publisher that is part of the driver's offered API."""
        pub = self.create_publisher(msg_type, topic)
        self._api.append(pub.topic)
        return pub

    def create_api_subscription(self, msg_type: type, topic: str, callback: Callable[[Any], None]) -> Any:
        """A command input that is part of the driver's API; exceptions become a FAULT."""
        sub = self.create_subscription(msg_type, topic, self._guarded(callback, topic))
        self._api.append(sub.topic)
        return sub

    def create_api_service(self, srv_type: Any, name: str, handler: Callable[[Any], Any]) -> Any:
        """A service that is part of the driver's API."""
        service = self.create_service(srv_type, name, handler)
        self._api.append(service.name)
        return service

    def create_device_subscription(self, msg_type: type, topic: str, callback: Callable[[Any], None],
                                   stream: str) -> Any:
        """Subscribe to a device-side topic; each message counts as data on ``stream``."""
        return self.create_subscription(msg_type, topic, self._guarded(callback, topic, stream=stream))

    def create_device_poll(self, period_s: float, poll: Callable[[], int], stream: str) -> Any:
        """Call ``poll()`` every ``period_s`` to read a non-blocking device (socket, serial port,
        ``can.Bus.recv(timeout=0)``); it returns how many device messages it handled, each
        counting as data on ``stream``.  A DeviceError it raises becomes a FAULT."""
        source = f"poll {stream}"

        def run(_unused: Any = None) -> None:
            count = poll()
            if count:
                self.device_data(stream)

        guarded = self._guarded(run, source)
        return self.create_timer(period_s, lambda: guarded(None))

    def device_data(self, stream: str) -> None:
        """Record that the device delivered data on ``stream`` now."""
        self._health.record(stream, self.now())

    def report_fault(self, reason: str, source: str = "device") -> None:
        """``source`` (default the device) is faulty until :meth:`clear_fault`."""
        self._health.set_fault(reason, source)
        self._refresh_status()

    def clear_fault(self, source: str = "device") -> None:
        """Withdraw the fault reported by ``source``."""
        self._health.set_fault(None, source)
        self._refresh_status()

    def report_degraded(self, reason: str | None, source: str = "device") -> None:
        """``source`` works with reduced capability (``None`` clears it)."""
        self._health.set_degraded(reason, source)
        self._refresh_status()

    def report_off(self, reason: str | None) -> None:
        """The device is powered off (``None``: back on)."""
        self._health.set_off(reason)
        self._refresh_status()

    @property
    def health(self) -> HealthReport:
        """The status now (evaluates freshness)."""
        return self._health.evaluate(self.now())

    @property
    def api(self) -> list[str]:
        """Fully qualified topic and service names this driver offers."""
        return list(self._api)

    def status_message(self) -> Any:
        """The DriverStatus message describing the driver now."""
        report = self._last_report if self._last_report is not None else self.health
        return carma_msgs.DriverStatus(
            header=header(self.now()), name=self.fqn, status=int(report.state),
            capabilities=list(self.capabilities), api=list(self._api), message=report.message,
        )

    # ------------------------------------------------------------- lifecycle
    def on_configure(self) -> None:
        params = self.params
        self._vehicle_id = params.vehicle_id or self._vehicle_id  # configured, or from the namespace (core)
        if not self._vehicle_id:
            raise ConfigError(f"driver {self.fqn}: vehicle_id is empty and the namespace has no vehicle segment")
        self._rng = (np.random.default_rng(params.seed) if params.seed is not None
                     else self.context.rng_for(self.fqn))
        self._api: list[str] = []
        self._health = HealthMonitor(self.declared_streams(), params.post_timeout_s)
        self._last_report: HealthReport | None = None
        self._io_faults: set[str] = set()
        self._announced_post = PostPhase.NOT_STARTED
        topic = params.discovery_topic or f"/{self._vehicle_id}/drivers/discovery"
        self._discovery_pub = self.create_publisher(carma_msgs.DriverStatus, topic)
        self.create_service(carma_msgs.GetStatus, "~/get_status", self._handle_get_status)
        self.create_service(carma_msgs.GetDriverApi, "~/get_api", self._handle_get_api)
        self.setup_device()
        self.create_timer(params.status_period_s, self._publish_status)
        self.create_timer(params.health_check_period_s, self._health_tick)

    def on_activate(self) -> None:
        self._run_post()

    def on_deactivate(self) -> None:
        self._discovery_pub.publish(carma_msgs.DriverStatus(
            header=header(self.now()), name=self.fqn, status=int(DriverState.OFF),
            capabilities=list(self.capabilities), api=list(self._api), message="driver stopped",
        ))
        self._last_report = None

    def on_cleanup(self) -> None:
        self.teardown_device()

    def on_shutdown(self) -> None:
        try:
            self.teardown_device()
        except Exception as exc:  # noqa: BLE001 - last words must not raise
            self.log.error(f"closing the device failed: {type(exc).__name__}: {exc}")

    # -------------------------------------------------------------- internals
    def _run_post(self) -> None:
        now = self.now()
        self._health.start_post(now)
        self._announced_post = PostPhase.RUNNING
        self._last_report = self._health.evaluate(now)
        self._publish_status()  # OFF, "POST running": the driver exists, its device is being checked
        try:
            result = self.post_device()
        except DeviceError as exc:
            self._health.device_check(False, str(exc))
        except Exception as exc:  # noqa: BLE001 - a broken device must not stop the platform
            self._health.device_check(False, f"{type(exc).__name__}: {exc}")
        else:
            self._health.device_check(True, result)
        self._refresh_status()

    def _health_tick(self) -> None:
        """Every ``health_check_period_s``: look for status changes.  Subclasses that have
        more to check at that period extend this rather than adding a timer of the same
        period (one timer fire instead of two, in the same order)."""
        self._refresh_status()

    def _guarded(self, callback: Callable[[Any], None], topic: str, *, stream: str | None = None,
                 silenced: Callable[[float], bool] | None = None) -> Callable[[Any], None]:
        """Run ``callback``; an exception becomes a FAULT that the next clean message clears.

        With ``stream``, each message first counts as device data on it (unless
        ``silenced(now)``, in which case the message is dropped unseen): one closure per
        device message instead of a chain of wrappers."""
        source = f"io {topic}"
        clock = self._clock
        health = self._health if stream is not None else None

        def run(msg: Any) -> None:
            if stream is not None:
                now = clock.now()
                if silenced is not None and silenced(now):
                    return
                health.record(stream, now)  # type: ignore[union-attr]
            try:
                callback(msg)
            except DeviceError as exc:
                self.log.error(f"device error on {topic}: {exc}")
                self._io_faults.add(source)
                self.report_fault(str(exc), source=source)
            except Exception as exc:  # noqa: BLE001 - report, do not crash the executor
                self.log.error(f"handling {topic} raised {type(exc).__name__}: {exc}")
                self._io_faults.add(source)
                self.report_fault(f"internal error handling {topic}: {type(exc).__name__}: {exc}",
                                  source=source)
            else:
                if source in self._io_faults:
                    self._io_faults.discard(source)
                    self.clear_fault(source=source)
        return run

    def _refresh_status(self) -> None:
        report = self._health.evaluate(self.now())
        previous = self._last_report
        self._last_report = report
        if report.post is not self._announced_post and report.post in (PostPhase.PASSED, PostPhase.FAILED):
            self._announced_post = report.post
            if report.post is PostPhase.PASSED:
                self.log.info(f"POST passed: {self._health.post_message}")
            else:
                self.log.error(f"POST failed: {self._health.post_message}")
        if previous is None or previous.state is not report.state:
            if previous is not None:
                level = {DriverState.OPERATIONAL: self.log.info, DriverState.DEGRADED: self.log.warn,
                         DriverState.FAULT: self.log.error, DriverState.OFF: self.log.warn}[report.state]
                level(f"status {previous.state.name} -> {report.state.name}: {report.message}")
            self._publish_status()

    def _publish_status(self) -> None:
        self._discovery_pub.publish(self.status_message())

    def _handle_get_status(self, request: Any) -> Any:
        self._last_report = self._health.evaluate(self.now())
        return carma_msgs.GetStatus.Response(status=self.status_message())

    def _handle_get_api(self, request: Any) -> Any:
        return carma_msgs.GetDriverApi.Response(api=list(self._api))
