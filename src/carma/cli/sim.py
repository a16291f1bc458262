"""``carma sim run|list``: run a scenario headless and report."""

from __future__ import annotations

import json
import math
import os
import signal
import sys
import threading
from pathlib import Path

from carma.core.errors import ConfigError


def register(sub) -> None:
    parser = sub.add_parser("sim", help="run simulated scenarios")
    verbs = parser.add_subparsers(dest="sim_verb", metavar="ACTION", required=True)
    run = verbs.add_parser(
        "run", help="run a scenario (a shipped name or a YAML file)",
        epilog="exit status: 0 run completed; 1 bad scenario, config or path (one line, before the run); "
               "3 a vehicle's node failed to configure or activate (one line naming each failed node; the run does not start); "
               "4 with --workers/--placement: a worker was lost, refused or never joined (one line naming it; partial report); "
               "130 / 143 stopped by Ctrl-C / SIGTERM (summary and report still written, marked interrupted). "
               "Runs longer than 20 s show a progress line when stderr is a terminal.")
    run.add_argument("scenario", help="scenario name (see 'carma sim list') or path")
    run.add_argument("--duration", type=float, help="simulated seconds (default: the scenario's)")
    run.add_argument("--seed", type=int, default=1, help="random seed (default 1)")
    run.add_argument("--step", type=float, help="world step in seconds (default: the scenario's)")
    run.add_argument("--report", help="write the JSON report to this file")
    run.add_argument("--log", help="write the platform log to this file")
    run.add_argument("--set", action="append", default=[], metavar="VEHICLE.KEY=VALUE",
                     help="override a CARMA vehicle's config, e.g. veh1.guidance.max_accel_mps2=1.5")
    run.add_argument("--no-platform", action="store_true",
                     help="world only: CARMA vehicles are driven by their simulated humans")
    run.add_argument("--realtime", action="store_true",
                     help="follow the wall clock instead of running as fast as possible")
    run.add_argument("--transport", choices=("inproc", "zenoh"), default="inproc",
                     help="inproc (default) or zenoh, so that other processes can tap the topics")
    run.add_argument("--zenoh-listen", default="tcp/127.0.0.1:7447", metavar="ENDPOINT",
                     help="with --transport zenoh: where this run listens (default %(default)s)")
    run.add_argument("--record", metavar="FILE.mcap",
                     help="record every topic to MCAP (sim timestamps; a path without .mcap is a rosbag2 "
                          "bag directory); see 'carma bag'")
    run.add_argument("--record-topics", nargs="+", metavar="PATTERN",
                     help="with --record: only these topics or globs (default every topic)")
    run.add_argument("--trace", metavar="DIR",
                     help="write per-vehicle time series CSV at the world step to DIR (as 'carma bag export')")
    run.add_argument("--plots", metavar="DIR",
                     help="write report figures (PNG) and an HTML page with the metrics to DIR "
                          "(as 'carma report')")
    run.add_argument("--ui", action="store_true",
                     help="serve the operator and observer pages and their rosbridge websocket while the run "
                          "lasts; prints the addresses and the operator token (CARMA_UI_TOKEN sets it). "
                          "Without --realtime the run is paced to real time for viewing (--ui-speed, --fast)")
    run.add_argument("--ui-port", type=int, default=9090, metavar="PORT",
                     help="with --ui: the port on 127.0.0.1 (default %(default)s, 0 = any free port)")
    run.add_argument("--ui-speed", type=float, default=None, metavar="X",
                     help="with --ui, without --realtime: hold the simulated run to X times real time "
                          "(default 1; 4 = four times faster)")
    run.add_argument("--fast", action="store_true",
                     help="with --ui: do not pace the run (as fast as it can; pages see it only while it lasts)")
    _add_lockstep_options(run)
    run.set_defaults(func=run_scenario)
    _add_worker_verb(verbs)
    lst = verbs.add_parser("list", help="list shipped scenarios")
    lst.set_defaults(func=list_scenarios)


def _add_lockstep_options(run) -> None:
    """Distributed runs (carma.sim.distributed): the CARMA vehicles' stacks in worker
    processes, in lockstep with the world."""
    group = run.add_argument_group("lockstep (one scenario across processes; docs/ARCHITECTURE.md 'Lockstep')")
    group.add_argument("--workers", type=int, metavar="N",
                       help="run the CARMA vehicles' stacks in N local worker processes, in lockstep with the "
                            "world (same report as --lockstep in one process); exit status 4 when a worker is "
                            "lost, refused or never joins (partial report naming it)")
    group.add_argument("--placement", metavar="FILE",
                       help="YAML pinning vehicles to named workers (vehicles: {veh1: w1, veh2: lab-pc}); "
                            "workers not started here join with 'carma sim worker --connect ... --name NAME'")
    group.add_argument("--lockstep", action="store_true",
                       help="in one process, deliver messages between the world and each vehicle at the "
                            "lockstep barriers (the reference a distributed run reproduces)")
    group.add_argument("--lockstep-listen", metavar="ENDPOINT",
                       help="where the coordinator listens for workers (default: a free port on 127.0.0.1; "
                            "e.g. tcp/0.0.0.0:7450 for workers on other machines)")
    group.add_argument("--join-timeout", type=float, default=30.0, metavar="S",
                       help="seconds to wait for every worker to join (default %(default)s)")
    group.add_argument("--barrier-timeout", type=float, default=60.0, metavar="S",
                       help="seconds a worker may take to reach a barrier before it is declared lost "
                            "(default %(default)s)")


def _add_worker_verb(verbs) -> None:
    worker = verbs.add_parser(
        "worker", help="join a lockstep run (carma sim run --workers/--placement) and host its vehicles",
        epilog="exit status: 0 the run ended and the report part was sent; 4 no run answered, the handshake "
               "refused this worker (platform version, message definitions, scenario) or the coordinator was lost")
    worker.add_argument("--connect", required=True, metavar="tcp/HOST:PORT", help="the coordinator's endpoint")
    worker.add_argument("--name", required=True, help="this worker's name (as in the placement file)")
    worker.add_argument("--join-timeout", type=float, default=30.0, metavar="S",
                        help="seconds to keep trying to join (default %(default)s)")
    worker.add_argument("--parent-pid", type=int, help=argparse_suppress())
    worker.add_argument("--log", help="write this worker's platform log to this file")
    worker.set_defaults(func=run_worker_verb)


def argparse_suppress():
    import argparse

    return argparse.SUPPRESS


def run_worker_verb(args) -> int:
    from carma.sim.distributed.placement import WORKER_NAME
    from carma.sim.distributed.worker import run_worker

    if not WORKER_NAME.match(args.name):
        raise ConfigError(f"--name {args.name!r}: letters, digits, _ . - only (at most 63)")
    if not args.connect.startswith("tcp/"):
        raise ConfigError(f"--connect {args.connect}: expected tcp/HOST:PORT")
    return run_worker(args.connect, args.name, join_timeout_s=args.join_timeout, parent_pid=args.parent_pid,
                      log_file=args.log)


def _run_distributed(args, report_path, progress) -> int:
    from carma.session import StackConfigureError
    from carma.sim.distributed.coordinator import DistributedRunError, run_distributed

    for option, bad in (("--transport zenoh", args.transport != "inproc"),
                        ("--record/--trace/--plots", args.record or args.trace or args.plots),
                        ("--ui", args.ui), ("--no-platform", args.no_platform)):
        if bad:
            raise ConfigError(f"{option} is not available with --workers/--placement (lockstep on the simulated clock)")
    try:
        with _StopOnSignals() as stopper:
            report = run_distributed(args.scenario, workers=args.workers or 0, placement_file=args.placement,
                                     seed=args.seed, duration_s=args.duration, step_s=args.step, overrides=args.set,
                                     endpoint=args.lockstep_listen, join_timeout_s=args.join_timeout,
                                     barrier_timeout_s=args.barrier_timeout, log_file=args.log,
                                     progress=progress, on_session=stopper.attach, realtime=args.realtime)
    except StackConfigureError as exc:
        _write_report(report_path, exc.report)
        print(f"error: {exc}", file=sys.stderr)
        return exc.exit_code
    except DistributedRunError as exc:
        _write_report(report_path, exc.report)
        print(summary_text(exc.report, args.report))
        print(f"error: {exc}", file=sys.stderr)
        return exc.exit_code
    finally:
        progress.clear()
    _write_report(report_path, report)
    print(summary_text(report, args.report))
    print(distributed_line(report["distributed"]))
    if report.get("interrupted"):
        print(f"interrupted by {stopper.received or 'a stop request'} at {report['sim_time_s']:.1f} s simulated",
              file=sys.stderr)
        return 130 if stopper.received == "SIGINT" else 143
    return 0


def distributed_line(d: dict) -> str:
    """One line per run: workers, their vehicles, CPU and barrier wait."""
    parts = []
    for name, w in d.get("workers", {}).items():
        cpu = "n/a" if w.get("cpu_s") is None else f"{w['cpu_s']:.1f} s"
        wait = "n/a" if w.get("barrier_wait_per_step_ms") is None else f"{w['barrier_wait_per_step_ms']:.2f} ms/step"
        link = ""
        if w.get("latency_ms"):
            link = f", latency p50 {w['latency_ms']['p50']:.3f} ms, clock offset {w['clock_offset_ms']:+.3f} ms"
        parts.append(f"{name} ({len(w['vehicles'])} vehicles, cpu {cpu}, wait {wait}{link})")
    c = d.get("coordinator", {})
    rt = d.get("realtime")
    paced = f"; real time: {rt['late_barriers']} barriers late, worst {rt['worst_lag_s']:.3f} s" if rt else ""
    return (f"  lockstep: {d.get('barriers', 0)} barriers; " + "; ".join(parts)
            + f"; world cpu {c.get('cpu_s', 0.0):.1f} s, wait {c.get('barrier_wait_per_step_ms', 0.0):.2f} ms/step"
            + paced)


def list_scenarios(args) -> int:
    from carma.sim.runner import load_scenario
    from carma.sim.scenario import scenario_names

    for name in scenario_names():
        scenario = load_scenario(name)
        first = (scenario.description or "").strip().splitlines()
        print(f"{name:<22} {first[0] if first else ''}")
    return 0


def check_output_path(option: str, value: str | None) -> Path | None:
    """An output file given on the command line, checked before the run: its directory
    exists (or can be made) and is writable, and the path is not a directory."""
    if not value:
        return None
    path = Path(value)
    if path.is_dir():
        raise ConfigError(f"{option} {value}: is a directory, not a file")
    parent = path.parent if str(path.parent) else Path(".")
    existing = parent
    while not existing.exists():
        existing = existing.parent
    if not existing.is_dir():
        raise ConfigError(f"{option} {value}: {existing} is not a directory")
    if not os.access(existing, os.W_OK | os.X_OK):
        raise ConfigError(f"{option} {value}: directory {existing} is not writable")
    if path.exists() and not os.access(path, os.W_OK):
        raise ConfigError(f"{option} {value}: file is not writable")
    return path


class Progress:
    """One progress line on a terminal for runs longer than ``min_duration_s`` simulated
    seconds, rewritten in place (``\\r``) at most every ``interval_s`` of wall time and
    cleared at the end.  Quiet when ``stream`` is not a terminal."""

    def __init__(self, stream=None, min_duration_s: float = 20.0, interval_s: float = 0.5) -> None:
        self.stream = sys.stderr if stream is None else stream
        self.min_duration_s = min_duration_s
        self.interval_s = interval_s
        self._last_wall = -math.inf
        self._width = 0
        isatty = getattr(self.stream, "isatty", None)
        self.enabled = bool(isatty and isatty())

    def __call__(self, sim_s: float, duration_s: float, wall_s: float) -> None:
        if not self.enabled or duration_s <= self.min_duration_s:
            return
        if wall_s - self._last_wall < self.interval_s and sim_s < duration_s:
            return
        self._last_wall = wall_s
        factor = f"{sim_s / wall_s:.1f}x real time" if wall_s > 0 else ""
        line = f"sim {sim_s:7.1f} / {duration_s:.1f} s  {factor}"
        self._width = max(self._width, len(line))
        self.stream.write("\r" + line.ljust(self._width))
        self.stream.flush()

    def clear(self) -> None:
        if self._width:
            self.stream.write("\r" + " " * self._width + "\r")
            self.stream.flush()
            self._width = 0


class _StopOnSignals:
    """SIGINT and SIGTERM ask the session to stop at its next step (the report is still
    written, marked interrupted); a second signal aborts at once."""

    SIGNALS = ("SIGINT", "SIGTERM")

    def __init__(self) -> None:
        self.session = None
        self.received: str | None = None
        self._previous: dict[int, object] = {}

    def attach(self, session) -> None:
        """Stop ``session`` on a signal; one already received (while it was being built)
        stops it at once."""
        self.session = session
        if self.received is not None:
            session.stop()

    def _handle(self, signum, frame) -> None:
        if self.received is not None:
            raise KeyboardInterrupt
        self.received = signal.Signals(signum).name
        if self.session is not None:
            self.session.stop()

    def __enter__(self) -> "_StopOnSignals":
        if threading.current_thread() is threading.main_thread():
            for name in self.SIGNALS:
                number = getattr(signal, name, None)
                if number is not None:
                    self._previous[number] = signal.signal(number, self._handle)
        return self

    def __exit__(self, *exc) -> None:
        for number, previous in self._previous.items():
            signal.signal(number, previous)
        self._previous.clear()


def _write_report(path: Path | None, report: dict) -> None:
    if path is None:
        return
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(report, indent=2) + "\n")


def run_scenario(args) -> int:
    from carma.session import Session, StackConfigureError

    report_path = check_output_path("--report", args.report)
    check_output_path("--log", args.log)
    if args.workers is not None or args.placement:
        return _run_distributed(args, report_path, Progress())
    record_path = _recording_path(args)
    options = {"listen": [args.zenoh_listen], "connect": []} if args.transport == "zenoh" else None
    progress = Progress()
    try:
        with _StopOnSignals() as stopper:
            session = Session(args.scenario, seed=args.seed, step_s=args.step, overrides=args.set,
                              platform=not args.no_platform, log_file=args.log, realtime=args.realtime,
                              transport=args.transport, transport_options=options,
                              record=str(record_path) if record_path else None,
                              record_topics=args.record_topics, lockstep=args.lockstep)
            stopper.attach(session)
            _add_ui(session, args)
            report = session.run(args.duration, progress)
    except StackConfigureError as exc:
        _write_report(report_path, exc.report)
        print(f"error: {exc}", file=sys.stderr)
        return exc.exit_code
    finally:
        progress.clear()
    _write_report(report_path, report)
    print(summary_text(report, args.report))
    _after_recording(args, record_path, report)
    if report.get("interrupted"):
        print(f"interrupted by {stopper.received or 'a stop request'} at {report['sim_time_s']:.1f} s simulated",
              file=sys.stderr)
        return 130 if stopper.received == "SIGINT" else 143
    return 0


def _recording_path(args) -> Path | None:
    """Where the run records: ``--record``, or a temporary file when only ``--trace`` or
    ``--plots`` need one (removed after they are written)."""
    for option in ("trace", "plots"):
        value = getattr(args, option, None)
        if value and Path(value).exists() and not Path(value).is_dir():
            raise ConfigError(f"--{option} {value}: is a file, not a directory")
    if args.record:
        path = Path(args.record)
        if path.suffix == ".mcap":
            check_output_path("--record", args.record)
        elif path.exists() and (not path.is_dir() or any(path.iterdir())):
            raise ConfigError(f"--record {args.record}: exists and is not an empty directory "
                              f"(a bag directory must be new; give FILE.mcap for one file)")
        return path
    if args.record_topics:
        raise ConfigError("--record-topics needs --record FILE.mcap")
    if args.trace or args.plots:
        import tempfile
        args._record_tmp = tempfile.TemporaryDirectory(prefix="carma-run-")
        return Path(args._record_tmp.name) / "run.mcap"
    return None


def _after_recording(args, record_path: Path | None, report: dict) -> None:
    if record_path is None:
        return
    try:
        if args.record:
            print(f"recording: {args.record}")
        if args.trace:
            from carma.bag.export import export_csv

            written = export_csv(record_path, args.trace)
            print(f"trace: {len(written)} vehicles in {args.trace}")
        if args.plots:
            from carma.report.html import write_report_page

            page = write_report_page(record_path, args.plots, report=report)
            print(f"plots: {page}")
    finally:
        tmp = getattr(args, "_record_tmp", None)
        if tmp is not None:
            tmp.cleanup()


def _add_ui(session, args) -> None:
    """With ``--ui``: the rosbridge server and the pages start with the session's nodes and
    stop with them (carma.ui); its figures land in the report under metrics.ui.  Without
    ``--realtime`` the simulated clock is paced to ``--ui-speed`` x real time (metrics.pacing)
    unless ``--fast``; the choice is printed."""
    speed, fast = getattr(args, "ui_speed", None), getattr(args, "fast", False)
    if not args.ui:
        if speed is not None or fast:
            raise ConfigError("--ui-speed and --fast pace a run for the UI: give them with --ui")
        return
    from carma.cli._ui import scene_provider
    from carma.ui.pacing import Pacer
    from carma.ui.service import UiService

    pacer = None
    if args.realtime:
        if speed is not None or fast:
            raise ConfigError("--ui-speed / --fast: not with --realtime (the run follows the wall clock)")
        pacing = "real time (wall clock, --realtime)"
    elif fast:
        if speed is not None:
            raise ConfigError("--ui-speed and --fast: give one of them")
        pacing = "not paced (--fast): the run goes as fast as it can, pages see it only while it lasts"
    else:
        pacer = Pacer(1.0 if speed is None else speed)
        pacing = (f"paced to {pacer.speed:g}x real time on the simulated clock "
                  f"(--ui-speed X to change, --fast for none, --realtime for the wall clock)")
    print(f"ui: {pacing}", file=sys.stderr)
    scenario = session.scenario
    config = {"source": "simulation", "scenario": scenario.name, "pacing": pacing,
              "speed": pacer.speed if pacer is not None else (None if fast else 1.0)}
    session.runner.metrics.append(UiService(port=args.ui_port, token=os.environ.get("CARMA_UI_TOKEN") or None,
                                            scene=scene_provider(scenario), config=config))
    if pacer is not None:
        session.runner.metrics.append(pacer)


def summary_text(report: dict, report_path: str | None) -> str:
    lines = [
        f"scenario {report['scenario']} (seed {report['seed']}): {report['sim_time_s']:.1f} s simulated"
        f"{' (INTERRUPTED)' if report.get('interrupted') else ''} "
        f"in {report['wall_time_s']:.1f} s ({report['real_time_factor']:.1f}x real time), "
        f"collisions {report['collisions']}",
    ]
    for vid, v in sorted(report["vehicles"].items()):
        line = f"  {vid:<10} {v['distance_m']:8.1f} m  mean {v['mean_speed_mps']:5.2f} m/s"
        if "guidance_engaged_s" in v:
            def fmt(key, spec):
                value = v.get(key)
                return "n/a" if value is None else format(value, spec)
            line += (f"  engaged {fmt('guidance_engaged_s', '.1f')} s"
                     f"  speed rms {fmt('speed_tracking_rms_mps', '.2f')} m/s"
                     f"  accel max {fmt('max_accel_mps2', '.2f')}/-{fmt('max_decel_mps2', '.2f')} m/s^2"
                     f"  min ttc {fmt('min_time_to_collision_s', '.1f')} s"
                     f"  downtrack rms {fmt('downtrack_error_rms_m', '.2f')} m"
                     f"  lane ok {fmt('lane_index_correct_fraction', '.3f')}")
        lines.append(line)
        mob = v.get("mobility") or {}
        changes = sum(1 for c in v.get("lane_changes", []) if c["event"] == "lane_change_completed")
        if any(mob.values()) or changes:
            lines.append(f"  {'':<10} mobility: {mob.get('requests_sent', 0)} requests sent "
                         f"({mob.get('acks_received', 0)} ACK, {mob.get('nacks_received', 0)} NACK received), "
                         f"{mob.get('requests_received', 0)} received ({mob.get('nacks_sent', 0)} NACKed); "
                         f"lane changes {changes}; planners {', '.join(v.get('plans_by_planner', {}))}")
        lines.extend(f"  {'':<10} {text}" for text in fault_lines(v))
        if v.get("platooning"):
            lines.append(f"  {'':<10} {vehicle_platooning_line(v['platooning'])}")
        if v.get("signal_approaches"):
            lines.append(f"  {'':<10} {vehicle_signal_line(v['signal_approaches'])}")
        if v.get("merge"):
            lines.append(f"  {'':<10} {vehicle_merge_line(v['merge'])}")
    lines.extend(platoon_lines(report.get("platoons")))
    signals = report.get("signals")
    if signals and signals.get("red_violations_total"):
        lines.append(f"  signals: RED VIOLATIONS {signals['red_violations_total']} in the world (traffic included)")
    radio = report.get("radio", {})
    if radio.get("dsrc_sent"):
        lines.append(f"  radio: dsrc {radio['dsrc_received']} received / {radio['dsrc_sent']} sent")
    if report.get("callback_errors"):
        lines.append(f"  callback errors: {len(report['callback_errors'])} (see the report)")
    rt = report.get("realtime")
    if rt:
        line = (f"  real time: integrated {100.0 * rt.get('integrated_fraction', 0.0):.2f} % of the clock, "
                f"{rt.get('overruns', 0)} late ticks (worst lag {rt.get('worst_lag_s', 0.0):.2f} s), "
                f"dropped {rt.get('dropped_s', 0.0):.2f} s, {rt.get('stalls', 0)} stalls")
        if rt.get("stalls"):
            line += f" (worst {rt.get('worst_stall_s', 0.0):.2f} s in {rt.get('worst_stall_callback', '?')})"
        lines.append(line)
    if report_path:
        lines.append(f"report: {report_path}")
    return "\n".join(lines)


_ALERT_LEVELS = ("FATAL", "WARNING", "CAUTION", "NOT_READY", "SHUTDOWN")  # DRIVERS_READY is news, not a fault


def _first(items: list[dict], key: str, limit: int = 2) -> str:
    shown = [f"{item['t_s']:.1f} s {item.get(key) or '?'}" for item in items[:limit]]
    more = f", +{len(items) - limit} more" if len(items) > limit else ""
    return "; ".join(shown) + more


def fault_lines(v: dict) -> list[str]:
    """What went wrong for one vehicle, as summary lines (``faults: none`` when nothing did).
    Only vehicles with platform metrics have fault keys."""
    if "alerts" not in v and "node_failures" not in v:
        return []
    out = []
    if v.get("collisions"):
        c = v["collisions"][0]
        out.append(f"COLLISIONS {len(v['collisions'])}: {c['t_s']:.1f} s with {c['with'] or '?'} "
                   f"at {c['relative_speed_mps']:.1f} m/s")
    alerts = v.get("alerts") or {}
    counts = [f"{level} {alerts[level]}" for level in _ALERT_LEVELS if alerts.get(level)]
    if counts:
        out.append("alerts: " + ", ".join(counts))
    if v.get("node_failures"):
        out.append(f"node failures {len(v['node_failures'])}: {v['node_failures'][0]}")
    if v.get("callback_errors"):
        out.append(f"callback errors {len(v['callback_errors'])}: {v['callback_errors'][0]}")
    if v.get("disengagements"):
        out.append(f"disengaged {len(v['disengagements'])}x: {_first(v['disengagements'], 'reason')}")
    if v.get("takeover_requests"):
        out.append(f"take-over requests {len(v['takeover_requests'])}: {_first(v['takeover_requests'], 'message')}")
    if v.get("overrides"):
        out.append(f"driver overrides {len(v['overrides'])} (first at {v['overrides'][0]['t_s']:.1f} s)")
    if v.get("emergency_interventions"):
        out.append(f"emergency interventions {len(v['emergency_interventions'])}: "
                   f"{_first(v['emergency_interventions'], 'reason')}")
    interventions = v.get("safety_interventions") or {}
    if interventions:
        out.append("safety interventions: " + ", ".join(f"{k} {n}" for k, n in interventions.items()))
    if v.get("planning_failures"):
        out.append(f"planning failures {v['planning_failures']}")
    if v.get("unavailable_plugins"):
        out.append("plug-ins unavailable: " + "; ".join(p["plugin"] for p in v["unavailable_plugins"][:3]))
    if v.get("left_route"):
        out.append(f"LEFT_ROUTE {len(v['left_route'])}x (first at {v['left_route'][0]['t_s']:.1f} s)")
    if v.get("capability_losses"):
        out.append("capabilities lost: " + "; ".join(c["reason"] for c in v["capability_losses"][:3]))
    if v.get("capabilities_unavailable"):
        out.append("never available: " + "; ".join(v["capabilities_unavailable"][:3]))
    if not out:
        return ["faults: none"]
    return ["faults: " + out[0], *out[1:]]


def _num(value, spec: str) -> str:
    return "n/a" if value is None else format(value, spec)


def vehicle_platooning_line(p: dict) -> str:
    """One vehicle's platooning summary: final state and platoon, time per state, fallback, rate."""
    states = ", ".join(f"{name} {seconds:.1f} s" for name, seconds in p.get("time_in_state_s", {}).items())
    platoon = f" in {p['final_platoon_id'][:8]}" if p.get("final_platoon_id") else ""
    return (f"platooning: {p.get('final_state') or '?'}{platoon} ({states or 'no state reported'}), "
            f"fallback {p.get('fallback_time_s', 0.0):.1f} s, {_num(p.get('messages_per_s'), '.1f')} msg/s")


def vehicle_signal_line(approaches: list[dict]) -> str:
    """One vehicle's signal approaches: stops, time stopped, red violations, passed."""
    parts = []
    for a in approaches:
        red = f", RED VIOLATIONS {a['red_violations']}" if a.get("red_violations") else ""
        passed = "passed" if a.get("passed") else "not passed"
        parts.append(f"intersection {a['intersection_id']} group {a['group_id']}: {a['stops']} stops, "
                     f"stopped {a['time_stopped_s']:.1f} s{red}, {passed}")
    return "signals: " + "; ".join(parts)


def vehicle_merge_line(m: dict) -> str:
    """One vehicle's ramp merge: merged or not and when, min time to collision, held, platoon joined."""
    when = f"merged at {m['time_s']:.1f} s" if m.get("success") and m.get("time_s") is not None else "NOT MERGED"
    joined = ", joined the platoon" if m.get("joined_platoon") else ""
    return (f"merge: {when}, min ttc {_num(m.get('min_time_to_collision_s'), '.1f')} s, "
            f"held {m.get('held_s', 0.0):.1f} s at the meter{joined}")


def platoon_lines(platoons: list[dict] | None) -> list[str]:
    """The platoon section of the summary: per platoon its size and formation, events,
    steady-state gap figures and the disturbance response (peak spacing error per follower)."""
    out = []
    for p in platoons or []:
        neg = p.get("negotiations", {})
        last = p["members"][-1]["members"] if p.get("members") else []
        out.append(f"  platoon {p['platoon_id'][:8]}: max {p['max_size']} members, formed at {p['formed_at_s']:.1f} s, "
                   f"{len(last)} at the end; joins {len(p.get('joins', []))}, leaves {len(p.get('leaves', []))}, "
                   f"handovers {len(p.get('handovers', []))}; join requests {neg.get('requests', 0)} "
                   f"({neg.get('accepted', 0)} accepted, {neg.get('rejected', 0)} rejected, "
                   f"{neg.get('timed_out', 0)} timed out)")
        a, b = p["steady_window_s"]
        line = (f"  {'':<10} steady {a:.1f}-{b:.1f} s: time gap {_num(p.get('time_gap_mean_s'), '.2f')} s, "
                f"gap error rms {_num(p.get('gap_error_rms_m'), '.2f')} m")
        if p.get("measured_gap_error_rms_m") is not None:
            line += (f" (as the plug-in measured: rms {p['measured_gap_error_rms_m']:.2f} m, "
                     f"its gap {_num(p.get('measured_gap_bias_m'), '+.2f')} m off the truth)")
        if p.get("steady_samples_not_engaged"):
            line += f"; {p['steady_samples_not_engaged']} samples with guidance NOT ENGAGED"
        fallback = sum((p.get("fallback_time_s") or {}).values())
        if fallback > 0:
            line += f"; ACC fallback {fallback:.1f} s in all"
        out.append(line)
        if p.get("max_spacing_error_m") is not None:
            peaks = ", ".join(_num(x, ".2f") for x in p["max_spacing_error_m"])
            verdict = {True: "string stable", False: "STRING UNSTABLE", None: "no stability verdict"}[
                p.get("string_stable")]
            line = (f"  {'':<10} disturbance from {p['disturbance_window_s'][0]:.1f} s: peak spacing error "
                    f"per follower {peaks} m ({verdict})")
            if p.get("disturbance_samples_not_engaged"):
                line += f"; {p['disturbance_samples_not_engaged']} samples with guidance NOT ENGAGED"
            out.append(line)
    return out
