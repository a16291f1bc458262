"""Arbitrator planning latency with every built-in plug-in loaded and active.

Drives the arbitrator along shipped routes the way guidance does (a replan every
``--step-m`` metres, speeds following the route's limit, the route seen through the
RouteAdapter guidance hands plug-ins) and times each ``Arbitrator.plan`` call with
``time.perf_counter``.  Every ``--conflict-every``-th replan a slower neighbour's
MobilityPath sits ahead in the host's lane, so the real conflict detector notifies
Yield and Yield plans too.  Prints p50 / p99 / max per replan and per plug-in call;
``--write`` also writes the Markdown section to out/bench_arbitrator.md (for docs/BENCHMARKS.md).

    PYTHONPATH=src .venv/bin/python bench/bench_arbitrator.py [--replans 2000] [--write]
"""

from __future__ import annotations

import argparse
import datetime
import os
import platform
import re
import sys
import time
from pathlib import Path

import numpy as np

from carma.environment.route.files import load_route_directory
from carma.environment.route.node import DEFAULT_ROUTE_DIRECTORY
from carma.guidance.arbitrator import Arbitrator
from carma.guidance.conflict_detector import ConflictDetector, RoutePath
from carma.guidance.planner import ManeuverPlanner
from carma.guidance.params import GuidanceParams
from carma.guidance.plugins.manager import PluginManager
from carma.guidance.plugins.registry import BUILTIN_PLUGINS
from carma.guidance.plugins.services import PluginServices, VehicleState
from carma.guidance.route_view import RouteAdapter

GOAL_P99_MS = 5.0
DEFAULT_ROUTES = ("freeway_onramp", "example_curved_freeway", "freeway_onramp_lane0")
CONFLICT_EVERY_TEXT = "4th"


def _percentile(values: list[float], q: float) -> float:
    return float(np.percentile(np.asarray(values), q)) if values else float("nan")


def run(route_name: str, replans: int, step_m: float, conflict_every: int = 4) -> dict:
    routes, _ = load_route_directory(DEFAULT_ROUTE_DIRECTORY)
    if route_name not in routes:
        raise SystemExit(f"route {route_name!r} not shipped; choose one of {', '.join(sorted(routes))}")
    route = RouteAdapter(routes[route_name])
    params = GuidanceParams()
    planner = ManeuverPlanner(params.vehicle_limits())
    detector = ConflictDetector()
    clock = {"now": 0.0}
    vehicle = {"state": VehicleState(valid=True)}
    alerts: list[str] = []

    def services(name: str) -> PluginServices:
        return PluginServices(name=name, clock=lambda: clock["now"], route_provider=lambda: route,
                              vehicle_state_provider=lambda: vehicle["state"], maneuver_planner=planner,
                              conflict_detector=detector, alert=lambda level, text: alerts.append(text),
                              tactical_lookup=lambda other: manager.tactical(other))

    manager = PluginManager(services, alert=lambda level, text: alerts.append(text),
                            required=params.required_plugins)
    loaded = manager.load(list(BUILTIN_PLUGINS))
    manager.initialize_all()
    arbitrator = Arbitrator(manager, params.arbitrator_params(), time.perf_counter,
                            lane_count_at=route.lane_count_at)
    latencies: list[float] = []
    overheads: list[float] = []
    searches: list[float] = []
    per_plugin: dict[str, list[float]] = {}
    failures = 0
    with_conflict = 0
    d, speed = 0.0, 0.0
    length = route.length_m
    for k in range(replans):
        now = clock["now"]
        if d > length - 60.0:  # start the route again, later (so old conflicts have expired)
            d, speed = 0.0, 0.0
            arbitrator.horizon.reset()
            clock["now"] += 60.0
            now = clock["now"]
        lane = route.required_lane_at(d)
        vehicle["state"] = VehicleState(now_s=now, downtrack_m=d, speed_mps=speed,
                                        lane_index=lane if lane is not None else 0, valid=True)
        if conflict_every > 0 and k % conflict_every == 0 and speed > 5.0:
            # A neighbour 60 m ahead in the host's lane at 60 % of the host's speed.
            t = now + 0.1 * np.arange(60)
            neighbour = RoutePath(t, d + 60.0 + 0.6 * speed * (t - now), np.zeros(60))
            detector.add_mobility_path("N-1", neighbour, now)
        else:
            detector.remove_mobility_path("N-1")
        manager.tick(now)
        t0 = time.perf_counter()
        result = arbitrator.plan(d, speed, now, route_length_m=length, entry_lane=vehicle["state"].lane_index)
        elapsed = time.perf_counter() - t0
        latencies.append(elapsed)
        overheads.append(elapsed - sum(call.elapsed_s for call in result.calls))
        if any(call.plugin == "Yield" for call in result.calls):
            with_conflict += 1
        for call in result.calls:
            per_plugin.setdefault(call.plugin, []).append(call.elapsed_s)
        if not result.ok:
            failures += 1
        else:
            # Share the plan with the detector as guidance does (notifies Yield of conflicts).
            points = np.asarray(result.trajectory.time_profile(now, d, speed), dtype=float)
            t0 = time.perf_counter()
            detector.set_host_path(RoutePath(points[:, 0], points[:, 1], np.zeros(len(points))), now)
            searches.append(time.perf_counter() - t0)
            next_d = min(d + step_m, result.trajectory.end_dist_m - 1.0)
            planned = result.trajectory.planned_speed_at(next_d)
            travelled = max(next_d - d, 0.0)
            clock["now"] += travelled / max(0.5 * (speed + (planned if planned is not None else speed)), 1.0)
            speed = planned if planned is not None else speed
            d = next_d
        clock["now"] += 0.1
    return {
        "route": route_name,
        "replans": replans,
        "loaded": loaded,
        "failures": failures,
        "with_conflict": with_conflict,
        "alerts": alerts,
        "latencies_s": latencies,
        "overheads_s": overheads,
        "searches_s": searches,
        "per_plugin_s": per_plugin,
    }


def report(results: list[dict], command: str) -> str:
    lines = [
        "# Guidance benchmarks",
        "",
        "## Arbitrator planning latency",
        "",
        f"Command: `{command}`",
        "",
        f"Date {datetime.date.today().isoformat()}; machine: {platform.machine()} "
        f"({_cpu_name()}, {os.cpu_count()} cores), Python {platform.python_version()}, {platform.system()}. "
        f"Plug-ins loaded: {', '.join(results[0]['loaded'])}. Yield plans whenever a neighbour's path "
        "conflicts with the host plan (a slower vehicle ahead in the host lane on every "
        f"{CONFLICT_EVERY_TEXT} replan).",
        "",
        "| route | replans | with Yield | failed | p50 ms | p99 ms | max ms | goal p99 < "
        f"{GOAL_P99_MS:.0f} ms |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for res in results:
        lat_ms = [x * 1e3 for x in res["latencies_s"]]
        p99 = _percentile(lat_ms, 99)
        lines.append(f"| {res['route']} | {res['replans']} | {res['with_conflict']} | {res['failures']} | "
                     f"{_percentile(lat_ms, 50):.3f} | {p99:.3f} | {max(lat_ms):.3f} | "
                     f"{'met' if p99 < GOAL_P99_MS else 'NOT met'} |")
    lines += ["", "Per plug-in call and the arbitrator's own share (all routes together):", "",
              "| part | calls | p50 ms | p99 ms | max ms |", "|---|---|---|---|---|"]
    merged: dict[str, list[float]] = {}
    for res in results:
        for name, values in res["per_plugin_s"].items():
            merged.setdefault(name, []).extend(values)
    for name, values in sorted(merged.items()):
        ms = [v * 1e3 for v in values]
        lines.append(f"| {name}.plan_trajectory | {len(ms)} | {_percentile(ms, 50):.3f} | "
                     f"{_percentile(ms, 99):.3f} | {max(ms):.3f} |")
    over = [x * 1e3 for res in results for x in res["overheads_s"]]
    lines.append(f"| arbitrator (ordering, copies, requests, verification) | {len(over)} | "
                 f"{_percentile(over, 50):.3f} | {_percentile(over, 99):.3f} | {max(over):.3f} |")
    search = [x * 1e3 for res in results for x in res["searches_s"]]
    lines.append(f"| conflict search of the new plan (not in Arbitrator.plan) | {len(search)} | "
                 f"{_percentile(search, 50):.3f} | {_percentile(search, 99):.3f} | {max(search):.3f} |")
    kinds: dict[str, int] = {}
    for res in results:
        for text in res["alerts"]:
            key = re.sub(r"\d+(\.\d+)?", "#", text)
            kinds[key] = kinds.get(key, 0) + 1
    if kinds:
        lines += ["", "Alerts raised during the run (numbers replaced by #):", ""]
        lines += [f"- {count} x {text}" for text, count in sorted(kinds.items())]
    lines += ["", "History: before the route span queries (Cruising and RouteFollowing sampled the route "
              "every metre), the same command on `freeway_onramp` alone, without conflicts, measured "
              "p50 4.536 ms, p99 19.603 ms per replan."]
    lines += ["", "LaneChange is tactical: its time is inside RouteFollowing's (it plans the route's lane "
              "changes; it negotiates only with neighbours in the target lane, which this benchmark does "
              "not place).", ""]
    return "\n".join(lines)


def _cpu_name() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown CPU"


def main(argv: list[str] | None = None) -> int:
    global CONFLICT_EVERY_TEXT
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--routes", default=",".join(DEFAULT_ROUTES))
    parser.add_argument("--replans", type=int, default=2000, help="replans per route")
    parser.add_argument("--step-m", type=float, default=40.0)
    parser.add_argument("--conflict-every", type=int, default=4, help="0: never a conflicting neighbour")
    parser.add_argument("--write", action="store_true", help="write the Markdown section to out/bench_arbitrator.md")
    args = parser.parse_args(argv)
    CONFLICT_EVERY_TEXT = f"{args.conflict_every}th" if args.conflict_every > 0 else "(no)"
    results = [run(name.strip(), args.replans, args.step_m, args.conflict_every)
               for name in args.routes.split(",") if name.strip()]
    command = ("PYTHONPATH=src .venv/bin/python bench/bench_arbitrator.py "
               + " ".join(argv if argv is not None else sys.argv[1:]))
    text = report(results, command.strip())
    print(text)
    if args.write:
        out = Path(__file__).resolve().parents[1] / "out" / "bench_arbitrator.md"
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_text(text, encoding="utf-8")
        print(f"wrote {out}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
