"""Traffic signal sweep: the TrafficSignal plug-in against plain approaches, seeds 1-20.

Runs, per seed, the ``traffic-signal`` (fixed time) and ``traffic-signal-actuated``
scenarios in these variants and prints one table (and ``--json`` writes every row):

* ``plugin``: veh1 with the TrafficSignal plug-in (the shipped scenario);
* ``loss30``: the same with 30 % DSRC frame loss (SPAT, MAP and BSMs);
* ``plugin_off``: veh1 with the plug-in turned off by its operator (``plugins_off``): a
  plain cruising CARMA vehicle, which does not see the signal and runs red lights;
* ``human``: veh1 replaced by a named human-driven vehicle at the same place and speed
  (a plain driver who sees the lights but no SPAT: stops on red, goes on green).

For the fixed-time plan the controller's cycle offset is drawn per seed
(``(13.7 * seed) mod cycle``); for the actuated one (whose cycle starts with the
controller) veh1's start is (``60 + (29 * seed) mod 240`` m); so the approach meets every
part of the cycle over the seeds.  Every variant of one seed uses the same offset, start
and traffic.

    PYTHONPATH=src python bench/bench_signal.py [--seeds 1-20] [--json out.json] [--duration 80]
        [--resume rows.jsonl]
"""

from __future__ import annotations

import argparse
import copy
import json
import sys
import time

from carma.core.params import load_yaml
from carma.session import run_session
from carma.sim.scenario import load_scenario, parse_scenario

CYCLE_S = 62.0


def variant(base: dict, name: str, seed: int, fixed: bool) -> dict:
    d = copy.deepcopy(base)
    app = d["infrastructure"][0]["apps"][0]
    veh = d["vehicles"][0]
    if fixed:
        app["offset_s"] = round((13.7 * seed) % CYCLE_S, 1)
    else:  # the actuated cycle starts with the controller: vary where veh1 starts instead
        veh["downtrack_m"] = 60 + (29 * seed) % 240
    if name == "loss30":
        d.setdefault("radio", {}).setdefault("dsrc", {})["base_loss"] = 0.3
    elif name == "plugin_off":
        veh["config"] = {"operator": {"plugins_off": ["TrafficSignal"]}}
    elif name == "human":
        d["vehicles"][0] = {"id": veh["id"], "type": "human", "lane": veh["lane"],
                            "downtrack_m": veh["downtrack_m"], "speed_mps": veh["speed_mps"]}
    return d


def run_one(scenario: str, name: str, seed: int, duration_s: float | None = None) -> dict:
    sc = load_scenario(scenario)
    data = variant(load_yaml(sc.source, what="scenario file"), name, seed, "actuated" not in scenario)
    report = run_session(parse_scenario(data, sc.source), seed=seed, duration_s=duration_s)
    approaches = [a for a in report["signals"]["approaches"] if a["vehicle"] == "veh1"]
    return {"scenario": scenario, "variant": name, "seed": seed,
            "stops": sum(a["stops"] for a in approaches),
            "time_stopped_s": round(sum(a["time_stopped_s"] for a in approaches), 1),
            "red_violations": sum(a["red_violations"] for a in approaches),
            "passed": all(a["passed"] for a in approaches) and bool(approaches),
            "red_violations_world": report["signals"]["red_violations_total"],
            "collisions": report["collisions"], "wall_s": round(report["wall_time_s"], 1)}


def parse_seeds(text: str) -> list[int]:
    lo, _, hi = text.partition("-")
    return list(range(int(lo), int(hi or lo) + 1))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", default="1-20")
    ap.add_argument("--scenarios", default="traffic-signal,traffic-signal-actuated")
    ap.add_argument("--variants", default="plugin,loss30,plugin_off,human")
    ap.add_argument("--json", default="")
    ap.add_argument("--duration", type=float, default=None, help="simulated seconds (default: the scenario's)")
    ap.add_argument("--resume", default="", help="JSON lines of rows already run (skipped, kept in the table)")
    args = ap.parse_args(argv)
    rows = []
    if args.resume:
        with open(args.resume) as fh:
            rows = [json.loads(line) for line in fh if line.strip().startswith("{")]
    done = {(r["scenario"], r["variant"], r["seed"]) for r in rows}
    t0 = time.monotonic()
    # seed by seed, so that a partial sweep covers every variant equally
    for seed in parse_seeds(args.seeds):
        for scenario in args.scenarios.split(","):
            for name in args.variants.split(","):
                if (scenario, name, seed) in done:
                    continue
                row = run_one(scenario, name, seed, args.duration)
                rows.append(row)
                print(json.dumps(row), flush=True)
    print(f"\n{'scenario':26s} {'variant':11s} {'runs':>4s} {'stops':>6s} {'stopped_s':>9s} {'red_viol':>8s} "
          f"{'world_red':>9s} {'collis':>6s}")
    for scenario in args.scenarios.split(","):
        for name in args.variants.split(","):
            sel = [r for r in rows if r["scenario"] == scenario and r["variant"] == name]
            if not sel:
                continue
            print(f"{scenario:26s} {name:11s} {len(sel):4d} {sum(r['stops'] for r in sel):6d} "
                  f"{sum(r['time_stopped_s'] for r in sel):9.1f} {sum(r['red_violations'] for r in sel):8d} "
                  f"{sum(r['red_violations_world'] for r in sel):9d} {sum(r['collisions'] for r in sel):6d}")
    print(f"wall {time.monotonic() - t0:.0f} s")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(rows, fh, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
