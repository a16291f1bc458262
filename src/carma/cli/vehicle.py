"""``carma vehicle run|check``: one CARMA vehicle on its (hardware) drivers, from a stack file.

``carma vehicle run STACK --route ROUTE`` is what ``docs/HARDWARE.md`` otherwise asks a user
to write in Python: it loads and validates the stack (a ``stack.yaml`` path, a directory
holding one, or the name of a vehicle directory under ``carma/data/vehicles``), builds the
vehicle's platform on the wall clock (:func:`carma.platform.add_vehicle_stack`), waits for
every driver's power-on self-test, prints a start-up summary (drivers and their status, the
route, the UI address and operator token with ``--ui``), prints alerts, driver status changes
and guidance state changes as they happen, and runs until Ctrl-C / SIGTERM or ``--duration``;
then it prints a final summary (each driver's status, the guidance state, the faults).

Validation happens before any device is opened: a missing file, a bad key, an unknown
driver, an unknown route or a driver configuration that does not match its DBC file is one
line ``error: ...`` and exit status 1.  A driver whose device cannot be opened or stays
silent does not stop the run: it is FAULT with the reason, the interface manager raises the
alert, the platform degrades (the platform's rule), and the summary says so.

``carma vehicle check STACK`` configures every driver without opening its device (DBC and
signal-map validation, sources and ports parsed, limits against the vehicle's) and prints one
line per driver; exit status 1 if any is wrong.  It needs no car.
"""

from __future__ import annotations

import signal
import sys
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from carma.cli._vehicle_console import (
    LibraryLogs,
    VehicleMonitor,
    driver_nodes,
    final_text,
    post_done,
    startup_text,
)
from carma.core.errors import ConfigError

__all__ = ["register", "resolve_stack_path", "load_vehicle_stack", "check_drivers", "DriverCheck",
           "VehicleMonitor"]

#: The stack file a vehicle directory holds.
STACK_FILE = "stack.yaml"


def register(sub) -> None:
    parser = sub.add_parser("vehicle", help="run or check one CARMA vehicle on its drivers (a stack file)")
    verbs = parser.add_subparsers(dest="vehicle_verb", metavar="ACTION", required=True)
    stack_help = ("a stack file (stack.yaml), a directory holding one, or a vehicle directory name "
                  "under carma/data/vehicles (e.g. carma_demo_sedan)")
    run = verbs.add_parser(
        "run", help="run a vehicle on the wall clock until Ctrl-C / SIGTERM or --duration",
        epilog="exit status: 0 stopped by Ctrl-C / SIGTERM or at the end of --duration (final summary printed); "
               "1 bad stack, key, driver, route, option or UI port (one line per error, before any device is "
               "opened); 3 a node failed to configure (one line per failed node; the run does not start). "
               "A driver whose device is absent is FAULT with its reason and the vehicle runs degraded.")
    run.add_argument("stack", help=stack_help)
    run.add_argument("--route", required=True, help="the route to follow (see 'carma route list')")
    run.add_argument("--vehicle-id", default="veh1", help="vehicle id and namespace (default %(default)s)")
    run.add_argument("--transport", choices=("inproc", "zenoh"), default="inproc",
                     help="inproc (default) or zenoh, so that other processes (carma ui, carma bag record, "
                          "carma topic) can reach the vehicle's topics")
    run.add_argument("--zenoh-listen", default="tcp/127.0.0.1:7447", metavar="ENDPOINT",
                     help="with --transport zenoh: where this vehicle listens (default %(default)s)")
    run.add_argument("--ui", action="store_true",
                     help="serve the rosbridge websocket (operator and observer UI); prints its address and the "
                          "operator token (CARMA_UI_TOKEN sets it)")
    run.add_argument("--ui-port", type=int, default=9090, metavar="PORT",
                     help="with --ui: the port on 127.0.0.1 (default %(default)s, 0 = any free port)")
    run.add_argument("--duration", type=float, default=0.0, metavar="S",
                     help="stop after S seconds of wall time (default 0: run until Ctrl-C / SIGTERM)")
    run.add_argument("--log", metavar="FILE", help="write the platform log to this file")
    run.add_argument("--seed", type=int, default=1, help="seed of the nodes' random generators (default 1)")
    run.set_defaults(func=run_vehicle)
    check = verbs.add_parser(
        "check", help="configure every driver without opening its device; one line per driver",
        epilog="exit status: 0 every driver configures; 1 a bad stack file or any driver error (its line says why).")
    check.add_argument("stack", help=stack_help)
    check.add_argument("--route", help="also check that this route exists")
    check.add_argument("--vehicle-id", default="veh1", help="vehicle id (default %(default)s)")
    check.set_defaults(func=check_vehicle)


# ----------------------------------------------------------------------------- loading

def resolve_stack_path(given: str) -> Path:
    """The stack file ``given`` names: a file, a directory holding ``stack.yaml``, or a vehicle
    directory name under ``carma/data/vehicles``.  ConfigError naming what was tried."""
    from carma.core.vehicle import VEHICLES_DIR

    path = Path(given).expanduser()
    if path.is_file():
        return path
    if path.is_dir():
        if (path / STACK_FILE).is_file():
            return path / STACK_FILE
        raise ConfigError(f"stack {given}: directory has no {STACK_FILE}")
    shipped = VEHICLES_DIR / given / STACK_FILE
    if "/" not in given and shipped.is_file():
        return shipped
    known = ", ".join(sorted(p.parent.name for p in VEHICLES_DIR.glob(f"*/{STACK_FILE}"))) or "none"
    raise ConfigError(f"stack {given}: no such file or directory, and no vehicle directory of that name "
                      f"in {VEHICLES_DIR} (shipped: {known})")


def _display(path: Path) -> str:
    """The stack file as a user would name it: relative to the shipped vehicles if it is one."""
    from carma.core.vehicle import VEHICLES_DIR

    try:
        return str(path.resolve().relative_to(VEHICLES_DIR.resolve()))
    except ValueError:
        return str(path)


def _beside_stack(data: dict[str, Any], stack_dir: Path) -> dict[str, Any]:
    """Relative ``dbc_path`` values that name a file beside the stack file point at it, so a
    vehicle directory copied anywhere keeps working; others are left to the driver (shipped
    vehicle directory, then the working directory)."""
    drivers = data.get("drivers")
    if not isinstance(drivers, dict):
        return data
    for entry in drivers.values():
        params = entry.get("params") if isinstance(entry, dict) else None
        if not isinstance(params, dict):
            continue
        dbc = params.get("dbc_path")
        if isinstance(dbc, str) and dbc and not Path(dbc).expanduser().is_absolute() and (stack_dir / dbc).is_file():
            params["dbc_path"] = str((stack_dir / dbc).resolve())
    return data


def _node_sections() -> dict[str, type]:
    """Stack section -> the node class it configures (its ``Params`` validate the section)."""
    from carma.environment.roadway.node import RoadwayNode
    from carma.environment.route.node import RouteNode
    from carma.environment.sensor_fusion.node import SensorFusionNode
    from carma.environment.transform.node import TransformServerNode
    from carma.environment.v2x.node import MessageNode
    from carma.guidance.node import GuidanceNode
    from carma.interface_manager.node import InterfaceManagerNode

    return {"interface_manager": InterfaceManagerNode, "transform": TransformServerNode, "route": RouteNode,
            "sensor_fusion": SensorFusionNode, "roadway": RoadwayNode, "message": MessageNode,
            "guidance": GuidanceNode}


def load_vehicle_stack(given: str, known_drivers: bool = True) -> tuple[Any, str, Path]:
    """Load and validate the stack ``given`` names: (StackConfig, source, path).

    Checks the top-level keys, every driver entry (a known driver name), the vehicle file and
    characteristics, and every node section's keys against its node's parameters; with
    ``known_drivers`` every driver name must be registered.  Driver parameters are checked by
    :func:`check_drivers`.  Each problem is a one-line ConfigError."""
    from carma.core.params import load_yaml, validate_params
    from carma.drivers.registry import default_registry
    from carma.platform import load_stack_config, stack_characteristics

    path = resolve_stack_path(given)
    source = _display(path)
    data = _beside_stack(load_yaml(path, what="stack file"), path.parent)
    config = load_stack_config(data, source)
    stack_characteristics(config, source)
    table = default_registry().table()
    for name, entry in config.drivers.items():
        if known_drivers and entry.driver not in table:
            raise ConfigError(f"{source}: key 'drivers.{name}.driver': unknown driver {entry.driver!r} "
                              f"(known: {', '.join(sorted(table))})")
    for section, node_cls in _node_sections().items():
        values = getattr(config, section)
        if values and getattr(node_cls, "Params", None) is not None:
            validate_params(node_cls.Params, values, f"{source}: {section}", prefix=section)
    return config, source, path


def check_vehicle_id(vehicle_id: str) -> str:
    """``vehicle_id`` if it can be a namespace token; ConfigError naming the option otherwise."""
    from carma.core import names

    try:
        names.validate_namespace(f"/{vehicle_id}")
    except Exception as exc:  # noqa: BLE001 - names raises its own error kinds; the wording is ours
        raise ConfigError(f"--vehicle-id {vehicle_id!r}: must be letters, digits or '_' and not start "
                          f"with a digit (a namespace token)") from exc
    if not vehicle_id:
        raise ConfigError("--vehicle-id: must not be empty")
    return vehicle_id


def check_route(config: Any, route_name: str) -> Any:
    """The route ``route_name`` from the stack's route directory; ConfigError listing the known ones."""
    from carma.environment.route.store import RouteStore, route_directory_path

    directory = route_directory_path(config.route.get("route_directory", ""))
    if not directory.is_dir():
        raise ConfigError(f"route directory {directory}: not found (key 'route.route_directory')")
    store = RouteStore.shared(directory)
    route = store.get(route_name)
    if route is None:
        raise ConfigError(f"--route {route_name}: no such route in {directory} "
                          f"(known: {', '.join(store.names()) or 'none'})")
    return route


# ----------------------------------------------------------------------------- check

@dataclass(frozen=True)
class DriverCheck:
    """What configuring one driver said: ``ok`` and a one-line ``text`` (its device, or the
    error).  ``loadable`` is false when the driver's class does not import (a missing vendor
    library): a run still starts, with the platform's stand-in FAULT driver in its place,
    whereas a configuration error stops it."""

    name: str
    driver: str
    ok: bool
    text: str
    loadable: bool = True

    def line(self) -> str:
        return f"{self.name:<12} {self.driver:<18} {'OK   ' if self.ok else 'ERROR'} {self.text}"


def _device_text(params: Any) -> str:
    """The device a configured driver will open, from its parameters (empty if it has none)."""
    parts = []
    bus = getattr(params, "bus", None)
    if bus is not None and hasattr(bus, "describe"):
        parts.append(f"bus {bus.describe()}")
    dbc = getattr(params, "dbc_path", "")
    if dbc:
        parts.append(f"DBC {_display(Path(dbc)) if Path(dbc).is_absolute() else dbc}")
    source = getattr(params, "source", "")
    if isinstance(source, str) and source:
        parts.append(f"source {source}")
    if hasattr(params, "obu_host") and hasattr(params, "obu_port"):
        parts.append(f"OBU udp {params.obu_host}:{params.obu_port}, listening on udp "
                     f"{params.listen_host}:{params.listen_port}")
    return ", ".join(parts)


def _failure_text(text: str) -> str:
    """``ctx.failures`` text without the exception class of a configuration error."""
    kind, sep, rest = text.partition(": ")
    return rest if sep and kind.endswith("Error") and "Config" in kind else text


def check_drivers(config: Any, source: str, vehicle_id: str = "veh1") -> list[DriverCheck]:
    """Configure every enabled driver of ``config`` in a scratch context (simulated clock,
    in-process transport), never activating it: no device is opened, no port bound."""
    from carma.core import Context
    from carma.drivers.errors import DriverLoadError, UnknownDriverError
    from carma.drivers.registry import default_registry
    from carma.platform import driver_params, stack_characteristics

    vehicle = stack_characteristics(config, source)
    registry = default_registry()
    results: list[DriverCheck] = []
    ctx = Context.simulated(seed=0, rosout=False)
    try:
        for name, entry in config.drivers.items():
            if not entry.enabled:
                results.append(DriverCheck(name, entry.driver, True, "disabled (enabled: false)"))
                continue
            try:
                cls = registry.load(entry.driver)
            except UnknownDriverError as exc:
                results.append(DriverCheck(name, entry.driver, False, f"key 'drivers.{name}.driver': {exc}"))
                continue
            except DriverLoadError as exc:
                results.append(DriverCheck(name, entry.driver, False, str(exc), loadable=False))
                continue
            try:
                params = driver_params(name, entry, vehicle_id, vehicle, source)
                before = len(ctx.failures)
                node = ctx.add_node(cls, name, f"/{vehicle_id}/drivers", params, activate=False,
                                    params_source=f"{source}: driver {name!r}",
                                    params_prefix=f"drivers.{name}.params")
            except ConfigError as exc:
                results.append(DriverCheck(name, entry.driver, False, str(exc)))
                continue
            failed = [f for f in ctx.failures[before:] if f[0] == node.fqn]
            if failed:
                results.append(DriverCheck(name, entry.driver, False, _failure_text(failed[0][2])))
            else:
                capabilities = "/".join(getattr(node, "capabilities", ())) or "no capability"
                device = _device_text(node.params)
                results.append(DriverCheck(name, entry.driver, True,
                                           f"{capabilities}" + (f"; {device}" if device else "")))
    finally:
        ctx.shutdown()
    return results


def check_vehicle(args) -> int:
    check_vehicle_id(args.vehicle_id)
    config, source, _path = load_vehicle_stack(args.stack, known_drivers=False)
    if args.route:
        check_route(config, args.route)
    results = check_drivers(config, source, args.vehicle_id)
    print(f"stack {source}: vehicle {config.vehicle!r}, {len(results)} drivers"
          + (f", route {args.route}" if args.route else ""))
    for result in results:
        print(f"  {result.line()}")
    bad = [r for r in results if not r.ok]
    print(f"{len(bad)} driver error{'s' if len(bad) != 1 else ''}" if bad else "every driver configures")
    return 1 if bad else 0


# ----------------------------------------------------------------------------- run

class _Stopper:
    """SIGINT / SIGTERM stop the run (the final summary is still printed); a second signal
    skips the summary.  A signal that arrives before spinning starts is remembered; signals
    during the shutdown are ignored, so that every driver closes its device (the controller's
    last command frame, Enable 0, always goes out)."""

    def __init__(self) -> None:
        self.ctx: Any = None
        self.received: str | None = None
        self.shutting_down = False
        self._previous: dict[int, Any] = {}

    def _handle(self, signum, frame) -> None:
        if self.shutting_down:
            return
        if self.received is not None:
            raise KeyboardInterrupt
        self.received = signal.Signals(signum).name
        if self.ctx is not None:
            self.ctx.stop()

    def __enter__(self) -> "_Stopper":
        if threading.current_thread() is threading.main_thread():
            for name in ("SIGINT", "SIGTERM"):
                number = getattr(signal, name, None)
                if number is not None:
                    self._previous[number] = signal.signal(number, self._handle)
        return self

    def __exit__(self, *exc: Any) -> None:
        for number, previous in self._previous.items():
            signal.signal(number, previous)
        self._previous.clear()


def _spin(ctx: Any, stopper: _Stopper, until_wall_s: float | None, predicate: Any = None) -> None:
    """Spin until a signal, ``until_wall_s`` (monotonic) or ``predicate()``, in short slices so
    that a signal received between two slices is never lost."""
    while stopper.received is None:
        remaining = None if until_wall_s is None else until_wall_s - time.monotonic()
        if remaining is not None and remaining <= 0:
            return
        slice_s = 1.0 if remaining is None else min(1.0, remaining)
        if predicate is not None:
            if ctx.spin_until_done(predicate, slice_s):
                return
        else:
            ctx.spin_for(slice_s)


def run_vehicle(args) -> int:
    import os

    from carma.cli.sim import check_output_path
    from carma.core import Context
    from carma.platform import add_vehicle_stack

    if args.duration < 0:
        raise ConfigError(f"--duration: must be >= 0 s, got {args.duration:g}")
    check_vehicle_id(args.vehicle_id)
    check_output_path("--log", args.log)
    config, source, _path = load_vehicle_stack(args.stack)
    route = check_route(config, args.route)
    config.route["route_name"] = args.route  # the command line wins over a route_name in the stack file
    checks = check_drivers(config, source, args.vehicle_id)
    bad = [c for c in checks if not c.ok and c.loadable]
    if bad:
        for c in bad:
            print(f"error: {source}: driver {c.name} ({c.driver}): {c.text}", file=sys.stderr)
        return 1
    for c in checks:
        if not c.loadable:  # the platform puts a FAULT stand-in in its place and raises the alert
            print(f"warning: {source}: driver {c.name}: {c.text}; the vehicle runs without it", file=sys.stderr)
    ui = None
    if args.ui:
        from carma.ui.service import UiService

        ui = UiService(port=args.ui_port, token=os.environ.get("CARMA_UI_TOKEN") or None, announce=None)
    options = {"listen": [args.zenoh_listen], "connect": []} if args.transport == "zenoh" else None
    started = time.monotonic()
    deadline = started + args.duration if args.duration > 0 else None
    with _Stopper() as stopper, LibraryLogs():
        ctx = Context.realtime(seed=args.seed, transport=args.transport, transport_options=options,
                               log_file=args.log)
        stopper.ctx = ctx
        try:
            if ui is not None:
                ui.attach(ctx)  # before any device opens: a taken port is one line, nothing else happened
            monitor = VehicleMonitor(ctx, args.vehicle_id)
            stack = add_vehicle_stack(ctx, args.vehicle_id, args.route, config, source=source)
            if ctx.failures:
                for fqn, what, text in ctx.failures:
                    print(f"error: {fqn} failed to {what}: {_failure_text(text)}", file=sys.stderr)
                return 3
            drivers = driver_nodes(stack)
            post_wait_s = max((getattr(n.params, "post_timeout_s", 3.0) for n in drivers.values()), default=0.0)
            post_until = time.monotonic() + post_wait_s + 0.5
            _spin(ctx, stopper, post_until if deadline is None else min(post_until, deadline),
                  lambda: post_done(drivers))
            print(startup_text(args, source, config, route, drivers, ui, deadline is not None), flush=True)
            for node in drivers.values():  # changes are news from the states the summary printed
                if node.is_active:
                    report = node.health
                    monitor.driver_status[node.fqn] = (report.state.name, report.message)
            monitor.echo_drivers = True
            _spin(ctx, stopper, deadline)
            ran_s = time.monotonic() - started
            why = stopper.received or ("--duration" if deadline is not None else "a stop request")
            print(final_text(args, ctx, stack, config, monitor, ran_s, why), flush=True)
        finally:
            stopper.shutting_down = True
            ctx.shutdown()
    return 0
