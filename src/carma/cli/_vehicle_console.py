"""The console of ``carma vehicle run`` (:mod:`carma.cli.vehicle`): what it prints while a
vehicle runs on its drivers -- live alerts, driver status and guidance state changes
(:class:`VehicleMonitor`), the start-up and final summaries -- and where the device libraries'
own log lines go (:class:`LibraryLogs`)."""

from __future__ import annotations

import logging
from typing import Any

__all__ = ["VehicleMonitor", "LibraryLogs", "driver_nodes", "post_done", "startup_text", "final_text"]


class VehicleMonitor:
    """Watches one vehicle through its topics, as an operator's console would: system alerts,
    driver status (discovery) and guidance state.  Prints each alert, each driver status change
    and each guidance state change as one line (``echo``), and keeps what the final summary
    needs.  Runs as a node of the vehicle (``/<vehicle>/vehicle_monitor``), on any transport;
    its callbacks and the summary both run on the executor's thread."""

    ALERT_NAMES = {1: "CAUTION", 2: "WARNING", 3: "FATAL", 4: "NOT_READY", 5: "DRIVERS_READY", 6: "SHUTDOWN"}
    #: Readiness alerts: a state the interface manager re-announces (printed and counted on change).
    READINESS = ("NOT_READY", "DRIVERS_READY")
    #: An event alert repeating the same text from the same source is printed again only after
    #: this [s] (every one is counted).
    repeat_after_s = 30.0
    #: Alerts kept with their text (the summary shows the first ones; every alert is counted).
    max_alerts_kept = 50

    def __init__(self, ctx: Any, vehicle_id: str, echo: Any = None) -> None:
        from carma.core.node import Node
        from carma.msgs import topics

        self.echo = echo or (lambda text: print(text, flush=True))
        self.started_s = 0.0
        self.alerts: dict[str, int] = {}
        self.alert_log: list[tuple[float, str, str, str]] = []  # (t, level, source, description)
        self.driver_status: dict[str, tuple[str, str]] = {}     # fqn -> (state, message)
        self.guidance_state = ""
        self.guidance_message = ""
        self.engage_blocker = ""
        self.engaged_s = 0.0
        self.engagements = 0
        self.disengagements = 0
        self.takeover_requests = 0
        self._engaged_since: float | None = None
        self._takeover = False
        self._printed: dict[tuple[str, str, str], float] = {}
        self._readiness: dict[str, tuple[str, str]] = {}
        #: Driver status changes are printed once this is set (the start-up summary shows
        #: each driver's status after POST; the changes during POST would repeat it).
        self.echo_drivers = False
        monitor = self
        ns = f"/{vehicle_id}"

        class _Node(Node):
            def on_configure(self) -> None:
                self.create_subscription(topics.SYSTEM_ALERT.msg_type, topics.SYSTEM_ALERT.under(ns), monitor._on_alert)
                self.create_subscription(topics.DRIVER_DISCOVERY.msg_type, topics.DRIVER_DISCOVERY.under(ns),
                                         monitor._on_driver)
                self.create_subscription(topics.GUIDANCE_STATE.msg_type, topics.GUIDANCE_STATE.under(ns),
                                         monitor._on_guidance)

        self.node = ctx.add_node(_Node, "vehicle_monitor", ns)
        self.started_s = self.node.now()

    def _t(self) -> float:
        """Seconds since the monitor started (the vehicle's start-up)."""
        return self.node.now() - self.started_s

    def _on_alert(self, msg: Any) -> None:
        t = self._t()
        level = self.ALERT_NAMES.get(int(msg.type), str(msg.type))
        if level in self.READINESS:
            # the interface manager re-announces readiness every few seconds: news only on change
            now_ready = (level, msg.description)
            if self._readiness.get(msg.source) == now_ready:
                return
            self._readiness[msg.source] = now_ready
        self.alerts[level] = self.alerts.get(level, 0) + 1
        if len(self.alert_log) < self.max_alerts_kept:
            self.alert_log.append((t, level, msg.source, msg.description))
        key = (level, msg.source, msg.description)
        last = self._printed.get(key)
        if level in self.READINESS or last is None or t - last >= self.repeat_after_s:
            self._printed[key] = t
            self.echo(f"{t:7.1f} s  alert {level}: {msg.description} ({msg.source})")

    def _on_driver(self, msg: Any) -> None:
        from carma.drivers.health import DriverState

        try:
            state = DriverState(int(msg.status)).name
        except ValueError:
            state = str(msg.status)
        previous = self.driver_status.get(msg.name)
        self.driver_status[msg.name] = (state, msg.message)
        if self.echo_drivers and previous is not None and previous[0] != state:
            self.echo(f"{self._t():7.1f} s  driver {msg.name.rsplit('/', 1)[-1]}: {previous[0]} -> {state}: "
                      f"{msg.message}")

    def _on_guidance(self, msg: Any) -> None:
        t = self._t()
        state = msg.state_name or str(msg.state)
        previous = self.guidance_state
        self.guidance_state = state
        self.guidance_message = msg.message
        self.engage_blocker = msg.engage_blocker
        now = self.node.now()
        if state == "ENGAGED" and previous != "ENGAGED":
            self.engagements += 1
            self._engaged_since = now
        elif previous == "ENGAGED" and state != "ENGAGED":
            self.disengagements += 1
            if self._engaged_since is not None:
                self.engaged_s += now - self._engaged_since
            self._engaged_since = None
        if msg.takeover_requested and not self._takeover:
            self.takeover_requests += 1
        self._takeover = bool(msg.takeover_requested)
        if state != previous:
            detail = f" ({msg.message})" if msg.message else ""
            self.echo(f"{t:7.1f} s  guidance {previous or '(none)'} -> {state}{detail}")

    def engaged_time_s(self) -> float:
        """Seconds guidance was ENGAGED so far (the current engagement included)."""
        extra = self.node.now() - self._engaged_since if self._engaged_since is not None else 0.0
        return self.engaged_s + extra


def driver_nodes(stack: Any) -> dict[str, Any]:
    return {name.split("/", 1)[1]: node for name, node in stack.nodes.items() if name.startswith("drivers/")}


def post_done(drivers: dict[str, Any]) -> bool:
    from carma.drivers.health import PostPhase

    for node in drivers.values():
        if not node.is_active:
            continue
        if node.health.post not in (PostPhase.PASSED, PostPhase.FAILED):
            return False
    return True


def _io_text(node: Any) -> str:
    """A driver's device counters (what it read, sent and dropped), where it keeps them."""
    parts = []
    for attr, label in (("frames_read", "frames in"), ("frames_sent", "frames out"),
                        ("sentences_read", "NMEA sentences"), ("epochs_published", "fixes"),
                        ("scans_published", "scans"), ("rx_frames", "V2X in"), ("tx_frames", "V2X out")):
        value = getattr(node, attr, None)
        if isinstance(value, int):
            parts.append(f"{value} {label}")
    errors = getattr(node, "errors", None)
    total = getattr(errors, "total", None)
    if isinstance(total, int) and total:
        kinds = ", ".join(f"{k.replace('_', ' ')} {n}" for k, n in sorted(errors.totals.items()))
        parts.append(f"bad input dropped: {kinds}")
    return ", ".join(parts)


def _driver_lines(drivers: dict[str, Any], config: Any, with_io: bool) -> list[str]:
    lines = []
    for name, node in drivers.items():
        entry = config.drivers.get(name)
        kind = entry.driver if entry is not None else type(node).__name__
        if not node.is_active:
            state, message = "NOT RUNNING", "not active (see the log)"
        else:
            report = node.health
            state, message = report.state.name, report.message
        line = f"    {name:<12} {kind:<18} {state:<11} {message}"
        io = _io_text(node) if with_io else ""
        lines.append(line + (f"  [{io}]" if io else ""))
    return lines


class _ForwardHandler(logging.Handler):
    """Passes each record to ``target`` (a logger), whose handlers then write it."""

    def __init__(self, target: logging.Logger) -> None:
        super().__init__()
        self.target = target

    def emit(self, record: logging.LogRecord) -> None:
        self.target.handle(record)


class LibraryLogs:
    """While a run lasts, the device libraries' loggers (python-can, cantools) write where the
    platform's log goes (``--log FILE``, else nowhere) instead of the terminal: python-can
    warns on every TCP segment boundary of a socketcand bus, which would bury the run's own
    lines.  Their records pass to the ``carma.devices`` logger, whose handlers are carma's."""

    LIBRARIES = ("can", "cantools")

    def __enter__(self) -> "LibraryLogs":
        self._handler = _ForwardHandler(logging.getLogger("carma.devices"))
        for name in self.LIBRARIES:
            logging.getLogger(name).addHandler(self._handler)
        return self

    def __exit__(self, *exc: Any) -> None:
        for name in self.LIBRARIES:
            logging.getLogger(name).removeHandler(self._handler)


def startup_text(args: Any, source: str, config: Any, route: Any, drivers: dict[str, Any], ui: Any,
                  timed: bool) -> str:
    length = getattr(getattr(route, "polyline", None), "length_m", None)
    length_text = f" ({length / 1000.0:.2f} km)" if isinstance(length, float) else ""
    ok = sum(1 for n in drivers.values() if n.is_active and n.health.state.name in ("OPERATIONAL", "DEGRADED"))
    lines = [f"vehicle {args.vehicle_id}: stack {source}, route {args.route}{length_text}, "
             f"transport {args.transport}" + (f" (listening on {args.zenoh_listen})" if args.transport == "zenoh" else ""),
             f"  drivers after POST ({ok} of {len(drivers)} up):"]
    lines += _driver_lines(drivers, config, with_io=False)
    if ui is not None:
        lines.append(f"ui: rosbridge at {ui.url}  operator token: {ui.token}")
    lines.append(f"running: {'until --duration ' + format(args.duration, 'g') + ' s or ' if timed else 'until '}"
                 f"Ctrl-C / SIGTERM")
    return "\n".join(lines)


def final_text(args: Any, ctx: Any, stack: Any, config: Any, monitor: VehicleMonitor, ran_s: float,
                why: str) -> str:
    drivers = driver_nodes(stack)
    lines = [f"vehicle {args.vehicle_id}: ran {ran_s:.1f} s on route {args.route}, stopped by {why}",
             "  drivers at the end:"]
    lines += _driver_lines(drivers, config, with_io=True)
    state = monitor.guidance_state or "no state received"
    guidance = (f"  guidance: {state}; engaged {monitor.engagements}x for {monitor.engaged_time_s():.1f} s, "
                f"disengaged {monitor.disengagements}x")
    if monitor.takeover_requests:
        guidance += f", take-over requests {monitor.takeover_requests}"
    if monitor.engage_blocker and state != "ENGAGED":
        guidance += f"; cannot engage: {monitor.engage_blocker}"
    lines.append(guidance)
    faults = []
    counts = [f"{level} {monitor.alerts[level]}" for level in ("FATAL", "WARNING", "CAUTION", "NOT_READY")
              if monitor.alerts.get(level)]
    if counts:
        faults.append("alerts " + ", ".join(counts))
    down = [name for name, node in drivers.items() if not node.is_active or node.health.state.name in ("FAULT", "OFF")]
    if down:
        faults.append("drivers down: " + ", ".join(down))
    if ctx.callback_errors:
        faults.append(f"callback errors {len(ctx.callback_errors)}: {ctx.callback_errors[0]}")
    stalls = getattr(ctx.executor, "stall_count", 0)
    if stalls:
        worst = ctx.executor.worst_stall
        faults.append(f"executor stalls {stalls} (worst {worst.duration_s:.2f} s in {worst.callback})")
    lines.append("  faults: " + ("; ".join(faults) if faults else "none"))
    first = [a for a in monitor.alert_log if a[1] in ("FATAL", "WARNING", "CAUTION", "NOT_READY")][:3]
    for t, level, _source, description in first:
        lines.append(f"    {t:7.1f} s {level}: {description}")
    return "\n".join(lines)
