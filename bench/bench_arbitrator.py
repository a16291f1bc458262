"""Arbitrator planning latency with every built-in plug-in loaded and active.

Drives the arbitrator along a shipped route the way guidance does (a replan every
``--step-m`` metres, speeds following the route's limit) and times each
``Arbitrator.plan`` call with ``time.perf_counter``.  Prints p50 / p99 / max per replan
and per plug-in call; ``--write`` also writes docs/BENCHMARKS_guidance.md.

    PYTHONPATH=src .venv/bin/python bench/bench_arbitrator.py [--replans 2000] [--write]
"""

from __future__ import annotations

import argparse
import platform
import statistics
import sys
import time
from pathlib import Path

import numpy as np

from carma.environment.route.files import load_route_directory
from carma.environment.route.node import DEFAULT_ROUTE_DIRECTORY
from carma.guidance.arbitrator import Arbitrator
from carma.guidance.conflict_detector import ConflictDetector
from carma.guidance.maneuvers import ManeuverPlanner
from carma.guidance.params import GuidanceParams
from carma.guidance.plugins.manager import PluginManager
from carma.guidance.plugins.registry import BUILTIN_PLUGINS
from carma.guidance.plugins.services import PluginServices, VehicleState

GOAL_P99_MS = 5.0


def _percentile(values: list[float], q: float) -> float:
    return float(np.percentile(np.asarray(values), q)) if values else float("nan")


def run(route_name: str, replans: int, step_m: float) -> dict:
    routes, _ = load_route_directory(DEFAULT_ROUTE_DIRECTORY)
    if route_name not in routes:
        raise SystemExit(f"route {route_name!r} not shipped; choose one of {', '.join(sorted(routes))}")
    route = routes[route_name]
    params = GuidanceParams()
    planner = ManeuverPlanner(params.vehicle_limits())
    detector = ConflictDetector()
    clock = {"now": 0.0}
    vehicle = {"state": VehicleState(valid=True)}
    alerts: list[str] = []

    def services(name: str) -> PluginServices:
        return PluginServices(name=name, clock=lambda: clock["now"], route_provider=lambda: route,
                              vehicle_state_provider=lambda: vehicle["state"], maneuver_planner=planner,
                              conflict_detector=detector)

    manager = PluginManager(services, alert=lambda level, text: alerts.append(text),
                            required=params.required_plugins)
    loaded = manager.load(list(BUILTIN_PLUGINS))
    manager.initialize_all()
    arbitrator = Arbitrator(manager, params.arbitrator_params(), time.perf_counter,
                            lane_count_at=lambda d: route.lane_count_at(d))
    latencies: list[float] = []
    overheads: list[float] = []
    per_plugin: dict[str, list[float]] = {}
    failures = 0
    d, speed = 0.0, 0.0
    length = route.length_m
    for k in range(replans):
        if d > length - 60.0:
            d, speed = 0.0, 0.0
            arbitrator.horizon.reset()
        lane = route.required_lane_at(d)
        vehicle["state"] = VehicleState(now_s=clock["now"], downtrack_m=d, speed_mps=speed,
                                        lane_index=lane if lane is not None else 0, valid=True)
        manager.tick(clock["now"])
        t0 = time.perf_counter()
        result = arbitrator.plan(d, speed, clock["now"], route_length_m=length,
                                 entry_lane=vehicle["state"].lane_index)
        elapsed = time.perf_counter() - t0
        latencies.append(elapsed)
        overheads.append(elapsed - sum(call.elapsed_s for call in result.calls))
        for call in result.calls:
            per_plugin.setdefault(call.plugin, []).append(call.elapsed_s)
        if not result.ok:
            failures += 1
        else:
            next_d = min(d + step_m, result.trajectory.end_dist_m - 1.0)
            planned = result.trajectory.planned_speed_at(next_d)
            speed = planned if planned is not None else speed
            d = next_d
        clock["now"] += 1.0
    return {
        "route": route_name,
        "replans": replans,
        "loaded": loaded,
        "failures": failures,
        "alerts": alerts,
        "latencies_s": latencies,
        "overheads_s": overheads,
        "per_plugin_s": per_plugin,
    }


def report(res: dict) -> str:
    lat_ms = [x * 1e3 for x in res["latencies_s"]]
    over_ms = [x * 1e3 for x in res["overheads_s"]]
    p50, p99, worst = _percentile(lat_ms, 50), _percentile(lat_ms, 99), max(lat_ms)
    lines = [
        "# Guidance benchmarks",
        "",
        "## Arbitrator planning latency",
        "",
        f"Command: `PYTHONPATH=src .venv/bin/python bench/bench_arbitrator.py --replans {res['replans']} --write`",
        "",
        f"Machine: {platform.machine()}, Python {platform.python_version()}, {platform.system()}. "
        f"Route `{res['route']}`, {res['replans']} replans, plug-ins loaded: {', '.join(res['loaded'])}; "
        f"failed plans: {res['failures']}.",
        "",
        "| per replan | p50 ms | p99 ms | max ms | goal p99 |",
        "|---|---|---|---|---|",
        f"| Arbitrator.plan | {p50:.3f} | {p99:.3f} | {worst:.3f} | < {GOAL_P99_MS:.0f} ms "
        f"({'met' if p99 < GOAL_P99_MS else 'NOT met'}) |",
        f"| arbitrator's own share (ordering, copies, requests, verification) | "
        f"{_percentile(over_ms, 50):.3f} | {_percentile(over_ms, 99):.3f} | {max(over_ms):.3f} | |",
        "",
        "| plug-in call | calls | p50 ms | p99 ms | max ms |",
        "|---|---|---|---|---|",
    ]
    for name, values in sorted(res["per_plugin_s"].items()):
        ms = [v * 1e3 for v in values]
        lines.append(f"| {name} | {len(ms)} | {_percentile(ms, 50):.3f} | {_percentile(ms, 99):.3f} | {max(ms):.3f} |")
    if res["alerts"]:
        lines += ["", "Alerts raised during the run:", ""] + [f"- {a}" for a in sorted(set(res["alerts"]))]
    totals = {name: sum(values) for name, values in res["per_plugin_s"].items()}
    top = max(totals, key=totals.get) if totals else "none"
    share = 100.0 * totals.get(top, 0.0) / max(sum(res["latencies_s"]), 1e-12)
    lines += ["", f"Mean {statistics.fmean(lat_ms):.3f} ms per replan. The arbitrator's own work is "
              f"{_percentile(over_ms, 99):.3f} ms at p99; the rest is plug-in planning time, "
              f"{share:.0f} % of it in {top}. Plug-ins that were not available (Yield without a conflict) "
              "or are tactical only (LaneChange, called by RouteFollowing) do not appear as calls.", ""]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--route", default="freeway_onramp")
    parser.add_argument("--replans", type=int, default=2000)
    parser.add_argument("--step-m", type=float, default=40.0)
    parser.add_argument("--write", action="store_true", help="write docs/BENCHMARKS_guidance.md")
    args = parser.parse_args(argv)
    res = run(args.route, args.replans, args.step_m)
    text = report(res)
    print(text)
    if args.write:
        out = Path(__file__).resolve().parents[1] / "docs" / "BENCHMARKS_guidance.md"
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_text(text, encoding="utf-8")
        print(f"wrote {out}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
