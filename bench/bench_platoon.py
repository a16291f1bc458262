"""The standard platoon disturbance with the Platooning plug-in, beside SUMO's figures.

    python bench/bench_platoon.py --seeds 1-20 --jobs 2
    python bench/bench_platoon.py --seeds 1-20 --vehicles 12
    python bench/bench_platoon.py --seeds 1-20 --loss 0.2
    python bench/bench_platoon.py --seeds 1-20 --lag-s 0.8 --time-gap-s 1.0
    python bench/bench_platoon.py --seeds 1-20 --scenario platoon

Runs ``platoon_disturbance`` (8 CARMA vehicles, REFERENCE "Standard platoon disturbance")
once per seed, optionally changed: ``--vehicles N`` (leader + N-1 followers, 22 m apart;
above 10, CARMA v2's maximum platoon size, the plug-in's ``max_platoon_size`` is raised to N),
``--loss P`` (DSRC base loss), ``--lag-s T`` (every vehicle's actuator lag), ``--time-gap-s H``
(the plug-in's time gap).  Prints per seed the platoon's size, formation time, steady gap
error RMS and time gap, and the peak spacing error per follower during the disturbance,
then the worst peak per follower over the seeds beside the SUMO figures of the reference,
the verdicts of issue 11's acceptance, and the real-time factor.  ``--json FILE`` writes
every figure.  Exit status 1 when a run collided.

``--scenario NAME`` runs a shipped scenario instead (``platoon``: issue 11's life cycle, 6 CARMA
vehicles that form one platoon, run the disturbance, lose a member and hand the platoon
over); it also counts per run the joins, leaves and leader handovers of every platoon and
the take-over requests, and prints in how many runs a single platoon of all the CARMA
vehicles formed and join, leave and handover all happened.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

import yaml

#: Peak spacing error per follower 1..7 [m], SUMO 1.28 (REFERENCE "Standard platoon disturbance").
SUMO_PLOEG = (1.11, 0.09, 0.08, 0.08, 0.07, 0.07, 0.06)
SUMO_ACC_06 = "string unstable (1.68x growth to the tail)"


def scenario_file(directory: Path, vehicles: int, loss: float | None) -> Path:
    """``platoon_disturbance`` with ``vehicles`` CARMA vehicles and DSRC base loss ``loss``."""
    from carma.sim.scenario import SCENARIOS_DIR

    data = yaml.safe_load((SCENARIOS_DIR / "platoon_disturbance.yaml").read_text())
    template = data["vehicles"][1]
    lead = data["vehicles"][0]
    spacing = 22.0
    first = lead["downtrack_m"]
    if first - spacing * (vehicles - 1) < 20.0:
        first = 20.0 + spacing * (vehicles - 1)
    lead["downtrack_m"] = first
    data["vehicles"] = [lead] + [dict(template, id=f"veh{k}", downtrack_m=first - spacing * k)
                                 for k in range(1, vehicles)]
    if loss is not None:
        data.setdefault("radio", {}).setdefault("dsrc", {})["base_loss"] = float(loss)
    data["name"] = f"platoon_disturbance_{vehicles}"
    path = directory / f"platoon_disturbance_{vehicles}_{loss}.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


def run_one(args: tuple[str, int, tuple[str, ...], float | None]) -> dict[str, Any]:
    from carma.session import run_session

    path, seed, sets, duration = args
    t0 = time.perf_counter()
    report = run_session(path, seed=seed, overrides=sets, duration_s=duration)
    wall = time.perf_counter() - t0
    platoons = sorted(report.get("platoons", []), key=lambda p: -p.get("max_size", 0))
    main = platoons[0] if platoons else {}
    vehicles = report["vehicles"]
    return {
        "joins": sum(len(p.get("joins") or []) for p in platoons),
        "leaves": sum(len(p.get("leaves") or []) for p in platoons),
        "handovers": sum(len(p.get("handovers") or []) for p in platoons),
        "takeover_requests": sum(len(v.get("takeover_requests") or []) for v in vehicles.values()),
        "seed": seed, "collisions": int(report["collisions"]), "sim_s": report["sim_time_s"], "wall_s": round(wall, 1),
        "real_time_factor": round(report["sim_time_s"] / wall, 2) if wall > 0 else None,
        "platoons": len(platoons), "size": main.get("max_size"), "formed_at_s": main.get("formed_at_s"),
        "gap_error_rms_m": main.get("gap_error_rms_m"), "time_gap_mean_s": main.get("time_gap_mean_s"),
        "max_spacing_error_m": main.get("max_spacing_error_m"), "string_stable": main.get("string_stable"),
        "fallback_s": round(sum((main.get("fallback_time_s") or {}).values()), 1),
        "guard": {k: v.get("safety_interventions") for k, v in vehicles.items() if v.get("safety_interventions")},
        "overrides": sum(len(v.get("disengagements") or []) for v in vehicles.values()),
        "max_decel_mps2": max((v.get("max_decel_mps2") or 0.0) for v in vehicles.values()),
    }


def _seeds(text: str) -> list[int]:
    if "-" in text:
        a, b = text.split("-", 1)
        return list(range(int(a), int(b) + 1))
    return [int(s) for s in text.split(",") if s]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", default="1-20")
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--vehicles", type=int, default=8, help="CARMA vehicles, the leader included (default 8)")
    ap.add_argument("--loss", type=float, default=None, help="DSRC base loss probability (default: the scenario's)")
    ap.add_argument("--lag-s", type=float, default=None, help="every vehicle's actuator lag [s]")
    ap.add_argument("--time-gap-s", type=float, default=None, help="the plug-in's time gap [s]")
    ap.add_argument("--duration", type=float, default=None, help="simulated seconds (default: the scenario's 200)")
    ap.add_argument("--param", action="append", default=[], metavar="NAME=VALUE",
                    help="a Platooning plug-in parameter on every vehicle (repeatable), e.g. max_decel_mps2=3.5")
    ap.add_argument("--scenario", default=None,
                    help="a shipped scenario instead of platoon_disturbance (e.g. platoon); --vehicles and "
                         "--loss do not apply")
    ap.add_argument("--json", default=None)
    args = ap.parse_args(argv)
    if args.vehicles < 3:
        ap.error("--vehicles must be at least 3")
    if args.scenario is not None and (args.loss is not None or args.vehicles != 8):
        ap.error("--vehicles and --loss change platoon_disturbance only, not --scenario")
    with tempfile.TemporaryDirectory(prefix="bench_platoon_") as tmp:
        if args.scenario is None:
            path = str(scenario_file(Path(tmp), args.vehicles, args.loss))
            carma_ids = [f"veh{k}" for k in range(args.vehicles)]
        else:
            from carma.sim.scenario import SCENARIOS_DIR

            scenario = SCENARIOS_DIR / f"{args.scenario}.yaml"
            if not scenario.is_file():
                ap.error(f"--scenario {args.scenario!r}: no {scenario}")
            path = str(scenario)
            carma_ids = [v["id"] for v in yaml.safe_load(scenario.read_text())["vehicles"] if v.get("type") == "carma"]
            args.vehicles = len(carma_ids)
        sets: list[str] = []
        for vid in carma_ids:
            if args.lag_s is not None:
                sets.append(f"{vid}.characteristics.actuator_lag_s={args.lag_s}")
            if args.vehicles > 10:  # CARMA v2's maximum platoon size is 10
                sets.append(f"{vid}.guidance.plugin_params.Platooning.max_platoon_size={args.vehicles}")
            if args.time_gap_s is not None:
                sets.append(f"{vid}.guidance.plugin_params.Platooning.time_gap_s={args.time_gap_s}")
            sets.extend(f"{vid}.guidance.plugin_params.Platooning.{item}" for item in args.param)
        jobs = [(path, seed, tuple(sets), args.duration) for seed in _seeds(args.seeds)]
        t0 = time.perf_counter()
        with ProcessPoolExecutor(max_workers=max(args.jobs, 1)) as pool:
            results = []
            for r in pool.map(run_one, jobs):
                results.append(r)
                peaks = r["max_spacing_error_m"] or []
                print(f"seed {r['seed']:3d}: collisions {r['collisions']}, platoons {r['platoons']}, size {r['size']}, "
                      f"formed {r['formed_at_s']} s, gap rms {r['gap_error_rms_m']} m, time gap {r['time_gap_mean_s']} s, "
                      f"peaks {' '.join(f'{p:.2f}' for p in peaks)}, stable {r['string_stable']}, "
                      f"fallback {r['fallback_s']} s, overrides {r['overrides']}, max decel {r['max_decel_mps2']:.2f}, "
                      f"joins {r['joins']}, leaves {r['leaves']}, handovers {r['handovers']}, "
                      f"take-overs {r['takeover_requests']}, guard {r['guard']}, "
                      f"RTF {r['real_time_factor']}", flush=True)
        wall = time.perf_counter() - t0
    n = len(results)
    followers = max((len(r["max_spacing_error_m"] or []) for r in results), default=0)
    worst = [max((r["max_spacing_error_m"][k] for r in results if r["max_spacing_error_m"]
                  and len(r["max_spacing_error_m"]) > k), default=float("nan")) for k in range(followers)]
    collided = sum(1 for r in results if r["collisions"])
    rms = [r["gap_error_rms_m"] for r in results if r["gap_error_rms_m"] is not None]
    single = sum(1 for r in results if r["size"] == args.vehicles)
    stable = sum(1 for r in results if r["string_stable"])
    f1_ok = sum(1 for r in results if r["max_spacing_error_m"] and r["max_spacing_error_m"][0] <= 1.5)
    print(f"\n{n} runs ({args.scenario or 'platoon_disturbance'}, {args.vehicles} vehicles, loss {args.loss}, "
          f"lag {args.lag_s}, time gap {args.time_gap_s}"
          f"{''.join(', ' + item for item in args.param)}); "
          f"wall {wall:.0f} s")
    print("follower            " + " ".join(f"{k + 1:>6d}" for k in range(followers)))
    print("worst peak [m]      " + " ".join(f"{p:6.2f}" for p in worst))
    print("SUMO Ploeg h 0.5 [m]" + " ".join(f"{p:6.2f}" for p in SUMO_PLOEG[:followers]) + "   (ideal comms, no lag noise)")
    print(f"SUMO ACC h 0.6: {SUMO_ACC_06}")
    print(f"collisions: {collided} of {n} runs; one platoon of all {args.vehicles}: {single} of {n}")
    if rms:
        print(f"steady gap error rms: mean {sum(rms) / len(rms):.3f} m, worst {max(rms):.3f} m (limit 0.5, goal 0.2)")
    print(f"follower 1 peak <= 1.5 m: {f1_ok} of {n}; last <= first (string stable): {stable} of {n}")
    lifecycle = sum(1 for r in results if r["joins"] and r["leaves"] and r["handovers"])
    print(f"join, leave and handover all happen: {lifecycle} of {n}; take-over requests: "
          f"{sum(r['takeover_requests'] for r in results)}; runs with a guard intervention: "
          f"{sum(1 for r in results if r['guard'])} of {n}")
    rtf = [r["real_time_factor"] for r in results if r["real_time_factor"]]
    if rtf:
        print(f"real-time factor per run (with {args.jobs} jobs on this machine): mean {sum(rtf) / len(rtf):.2f}x")
    if args.json:
        Path(args.json).write_text(json.dumps({"args": vars(args), "results": results, "worst_peaks_m": worst,
                                               "sumo_ploeg_m": SUMO_PLOEG}, indent=1))
    return 1 if collided else 0


if __name__ == "__main__":
    sys.exit(main())
