"""A shipped scenario over many seeds: collisions, take-overs, LEFT_ROUTE, lane changes.

    python bench/bench_sweep.py platoon_disturbance --seeds 101-120 --jobs 2
    python bench/bench_sweep.py yield --seeds 101-120 --set veh1.characteristics.actuator_lag_s=1.0
    python bench/bench_sweep.py onramp_merge --seeds 101-120 --json out/onramp.json

One line per run (as it finishes, in seed order), then a summary: runs with a collision,
runs with LEFT_ROUTE, take-over requests, driver overrides, guard interventions by level,
planning failures, lane changes completed (and where), wall time.  ``--set`` takes the
same VEHICLE.KEY=VALUE overrides as ``carma sim run``.  Exit status 1 when any run had a
collision.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from typing import Any


def _count(value: Any) -> int:
    if isinstance(value, (list, tuple)):
        return len(value)
    if isinstance(value, dict):
        return int(sum(v for v in value.values() if isinstance(v, (int, float))))
    return int(value or 0)


def run_one(args: tuple[str, int, tuple[str, ...], float | None]) -> dict[str, Any]:
    from carma.session import run_session

    name, seed, sets, duration = args
    t0 = time.perf_counter()
    report = run_session(name, seed=seed, overrides=sets, duration_s=duration)
    out: dict[str, Any] = {"seed": seed, "collisions": int(report["collisions"]),
                           "sim_s": report["sim_time_s"], "wall_s": round(time.perf_counter() - t0, 1),
                           "vehicles": {}}
    for vid, v in report["vehicles"].items():
        if "guidance_final_state" not in v:
            continue  # not a CARMA vehicle
        changes = [c for c in v.get("lane_changes", []) if c.get("event") == "lane_change_completed"]
        out["vehicles"][vid] = {
            "collisions": _count(v.get("collisions", [])),
            "left_route": _count(v.get("left_route", [])),
            "takeovers": _count(v.get("takeover_requests", [])),
            "overrides": _count(v.get("overrides", [])),
            "interventions": dict(v.get("safety_interventions", {}) or {}),
            "planning_failures": _count(v.get("planning_failures", 0)),
            "lane_changes_at_m": [round(float(c.get("downtrack_m", -1.0)), 1) for c in changes],
            "engaged_s": v.get("guidance_engaged_s"),
            "min_ttc_s": v.get("min_time_to_collision_s"),
        }
    return out


def _seeds(text: str) -> list[int]:
    seeds: list[int] = []
    for part in text.split(","):
        a, sep, b = part.partition("-")
        seeds.extend(range(int(a), int(b) + 1) if sep else [int(a)])
    return seeds


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("scenario")
    parser.add_argument("--seeds", default="101-120")
    parser.add_argument("--jobs", type=int, default=1)
    parser.add_argument("--duration", type=float, default=None, help="simulated s (default: the scenario's)")
    parser.add_argument("--set", action="append", default=[], metavar="VEHICLE.KEY=VALUE")
    parser.add_argument("--json", help="write every run to this file")
    args = parser.parse_args(argv)
    try:
        seeds = _seeds(args.seeds)
    except ValueError:
        parser.error(f"--seeds {args.seeds!r}: expected e.g. 101-120 or 101,105")
    jobs = [(args.scenario, s, tuple(args.set), args.duration) for s in seeds]
    runs = []
    t0 = time.perf_counter()
    with ProcessPoolExecutor(max(1, args.jobs)) as pool:
        for r in pool.map(run_one, jobs):
            runs.append(r)
            veh = r["vehicles"]
            worst = ", ".join(f"{vid}: tko {v['takeovers']} ovr {v['overrides']} lc {v['lane_changes_at_m']}"
                              for vid, v in veh.items() if v["takeovers"] or v["overrides"] or v["lane_changes_at_m"])
            print(f"seed {r['seed']}: collisions {r['collisions']}, LEFT_ROUTE "
                  f"{sum(v['left_route'] for v in veh.values())}, {r['sim_s']:.0f} s in {r['wall_s']:.0f} s"
                  f"{'; ' + worst if worst else ''}", flush=True)
    n = len(runs)
    with_collision = sum(1 for r in runs if r["collisions"])
    left = sum(1 for r in runs if any(v["left_route"] for v in r["vehicles"].values()))
    takeover_runs = sum(1 for r in runs if any(v["takeovers"] for v in r["vehicles"].values()))
    levels: dict[str, int] = {}
    for r in runs:
        for v in r["vehicles"].values():
            for level, k in v["interventions"].items():
                levels[level] = levels.get(level, 0) + int(k)
    print(f"\n{args.scenario}, seeds {args.seeds}{' ' + ' '.join(args.set) if args.set else ''}: "
          f"{n} runs, {with_collision} with a collision, {left} with LEFT_ROUTE, {takeover_runs} with a "
          f"take-over request; guard interventions {levels or 'none'}; wall {time.perf_counter() - t0:.0f} s")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(runs, fh, indent=1)
    return 1 if with_collision else 0


if __name__ == "__main__":
    sys.exit(main())
