"""How the whole platform scales with the number of CARMA vehicles in one process.

Cases (each in its own Python process, one after another, so peak RSS and start-up are per
case and the machine's other core stays free):

* ``N`` (default 1, 5, 10, 20): N CARMA vehicles (default settings) + about 100 IDM/MOBIL
  traffic vehicles on ``freeway_long`` (6 km, 2 lanes), 120 simulated seconds;
* ``platoon``: the shipped ``platoon_disturbance`` scenario (7 CARMA vehicles behind a human
  leader), 200 simulated seconds.

For each case it prints the real-time factor (simulated s / wall s of the loop), the wall
time per CARMA vehicle per simulated second, the start-up time (process start to the first
step: imports, scenario, routes, node configuration) and the peak RSS.

``--src NAME=DIR`` (repeatable) runs the same cases against other source trees, e.g. a
worktree of an old commit, in the same run and interleaved, so that the ratio between them
is measured on the same (noisy, shared) machine::

    git worktree add /tmp/base cbc4004
    python bench/bench_scale.py --src old=/tmp/base/src --src new=src
    python bench/bench_scale.py --cases 5,20 --duration 60       # quicker
    python bench/bench_scale.py --json out/scale.json

``--workers LIST`` (e.g. ``0,1,2``) runs every case once per entry: ``0`` in one process as
above (no lockstep), ``L`` in one process with lockstep delivery (``carma sim run
--lockstep``, the reference of a distributed run), ``N >= 1`` with the CARMA vehicles' stacks
in N local worker processes in lockstep with the world (``carma sim run --workers N``;
start-up then includes the workers' own build, in parallel).  For distributed entries it
also prints the CPU time of the world and of each worker, and the barrier figures: how long
a worker waits per step (for the world and the slowest worker, plus the exchange) and the
coordinator's exchange per barrier (merge, frame, answer), the one-way latency to each
worker (p50) and the barrier overhead per step (barriers per step x (exchange + the
slowest worker's round trip))::

    python bench/bench_scale.py --cases 20 --duration 60 --workers 1,2
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DEFAULT_CASES = ("1", "5", "10", "20", "platoon")
TRAFFIC_PER_KM_PER_LANE = 8.0   # 6 km x 2 lanes -> about 96 vehicles
CARMA_SPACING_M = 70.0
CARMA_FIRST_M = 300.0

# Runs inside the measured process: only public, long-standing API (load_scenario /
# parse_scenario and carma.session.run_session), so that older source trees run it too.
WORKER = r"""
import json, resource, sys, time
t_start = time.perf_counter()
case, duration, seed = sys.argv[1], float(sys.argv[2]), int(sys.argv[3])
from carma.session import run_session
from carma.sim.scenario import load_scenario, parse_scenario
if case == "platoon":
    scenario = load_scenario("platoon_disturbance")
    carma_n = len(scenario.carma_vehicles)
else:
    carma_n = int(case)
    vehicles = []
    for i in range(carma_n):
        lane, k = i % 2, i // 2
        vehicles.append({"id": f"veh{i + 1}", "type": "carma", "lane": lane,
                         "downtrack_m": @FIRST@ + @SPACING@ * k + (35.0 if lane else 0.0),
                         "speed_mps": 25.0})
    data = {"name": f"scale_{carma_n}", "description": "bench_scale", "road": "freeway_long",
            "duration_s": duration, "step_s": 0.1, "vehicles": vehicles,
            "traffic": {"initial": {"vehicles_per_km": @DENSITY@, "speed_mps": 25.0},
                        "flows": [{"lane": 0, "rate_vph": 700, "entry_speed_mps": 24.0},
                                  {"lane": 1, "rate_vph": 800, "entry_speed_mps": 27.0}]}}
    scenario = parse_scenario(data, "bench_scale")
workers = sys.argv[4] if len(sys.argv) > 4 else "0"
if workers == "0":
    report = run_session(scenario, seed=seed, duration_s=duration)
elif workers == "L":
    from carma.session import Session
    report = Session(scenario, seed=seed, lockstep=True).run(duration)
else:  # the workers load the scenario from a file
    import tempfile, yaml
    from carma.sim.distributed.coordinator import run_distributed
    ref = "platoon_disturbance"
    if case != "platoon":
        tmp = tempfile.NamedTemporaryFile("w", suffix=".yaml", delete=False)
        yaml.safe_dump(data, tmp)
        tmp.close()
        ref = tmp.name
    report = run_distributed(ref, workers=int(workers), seed=seed, duration_s=duration, barrier_timeout_s=120.0)
t_end = time.perf_counter()
loop = float(report["wall_time_s"])
collisions = report.get("collisions", report.get("events", {}).get("collision", 0))
print(json.dumps({"case": case, "carma": carma_n, "sim_s": float(report["sim_time_s"]), "loop_wall_s": loop,
                  "startup_s": t_end - t_start - loop,
                  "vehicles_max": report.get("vehicles_max", report.get("vehicle_count_max")),
                  "peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0,
                  "collisions": collisions if isinstance(collisions, int) else len(collisions),
                  "workers": workers, "distributed": report.get("distributed")}))
""".replace("@FIRST@", repr(CARMA_FIRST_M)).replace("@SPACING@", repr(CARMA_SPACING_M)).replace(
    "@DENSITY@", repr(TRAFFIC_PER_KM_PER_LANE))


def run_case(src: str, case: str, duration: float, seed: int, workers: str = "0") -> dict:
    env = dict(os.environ, PYTHONPATH=str(Path(src).resolve()), PYTHONHASHSEED="0")
    args = [case, str(duration), str(seed)] + ([workers] if workers != "0" else [])
    proc = subprocess.run([sys.executable, "-c", WORKER, *args],
                          capture_output=True, text=True, env=env, cwd=str(ROOT))
    lines = [ln for ln in proc.stdout.splitlines() if ln.startswith("{")]
    if proc.returncode != 0 or not lines:
        tail = (proc.stderr.strip().splitlines() or ["(no output)"])[-1]
        raise SystemExit(f"bench_scale: case {case} with {src} failed (exit {proc.returncode}): {tail}")
    return json.loads(lines[-1])


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--cases", default=",".join(DEFAULT_CASES),
                        help="comma-separated: numbers of CARMA vehicles, and/or 'platoon'")
    parser.add_argument("--duration", type=float, default=120.0, help="simulated s of the N cases")
    parser.add_argument("--platoon-duration", type=float, default=200.0, help="simulated s of 'platoon'")
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--src", action="append", default=[], metavar="NAME=DIR",
                        help="source tree(s) to measure (default: this checkout's src)")
    parser.add_argument("--json", help="write every measurement to this file")
    parser.add_argument("--workers", default="0",
                        help="comma-separated: 0 (one process), L (one process, lockstep), N (N worker processes)")
    args = parser.parse_args(argv)

    trees = []
    for item in args.src or [f"this={ROOT / 'src'}"]:
        name, sep, path = item.partition("=")
        if not sep or not Path(path).is_dir():
            parser.error(f"--src {item!r}: expected NAME=DIR with an existing directory")
        trees.append((name, path))
    cases = [c.strip() for c in args.cases.split(",") if c.strip()]
    for c in cases:
        if c != "platoon" and not (c.isdigit() and int(c) >= 1):
            parser.error(f"--cases: {c!r} is neither a positive number nor 'platoon'")

    workers_list = [w.strip() for w in args.workers.split(",") if w.strip()]
    for w in workers_list:
        if w != "L" and not w.isdigit():
            parser.error(f"--workers: {w!r} is neither a count nor L")
    print(f"# bench_scale {time.strftime('%Y-%m-%d')} on {platform.node()} ({os.cpu_count()} cores), "
          f"python {platform.python_version()}, seed {args.seed}")
    rows = []
    for case in cases:
        duration = args.platoon_duration if case == "platoon" else args.duration
        for name, src in trees:  # interleaved: the trees see the same machine state
            for workers in workers_list:
                r = run_case(src, case, duration, args.seed, workers)
                r["tree"] = name
                rows.append(r)
                rtf = r["sim_s"] / r["loop_wall_s"]
                per = r["loop_wall_s"] / (r["carma"] * r["sim_s"])
                label = {"0": "1 proc", "L": "lockstep"}.get(workers, f"{workers} wrk")
                print(f"{name:>8}  {case:>7}  {label:>8}  CARMA {r['carma']:>2}  {r['sim_s']:6.1f} s in "
                      f"{r['loop_wall_s']:7.1f} s  RTF {rtf:6.2f}x  {per * 1000:6.1f} ms/vehicle/sim-s  "
                      f"start-up {r['startup_s']:5.2f} s  peak RSS {r['peak_rss_mb']:6.0f} MB  "
                      f"collisions {r['collisions']}", flush=True)
                d = r.get("distributed")
                if d:
                    c = d["coordinator"]
                    ws = "; ".join(f"{n} cpu {w['cpu_s']:.1f} s wait {w['barrier_wait_per_step_ms']:.2f} ms/step "
                                   f"latency p50 {w['latency_ms']['p50']:.3f} ms"
                                   for n, w in d["workers"].items())
                    # The protocol's own cost per step: per barrier the coordinator's exchange
                    # (merge, frame, answer) and a round trip on the link (2 x one-way p50).
                    trip = max(2.0 * w["latency_ms"]["p50"] for w in d["workers"].values())
                    r["barrier_overhead_ms_per_step"] = d["barriers_per_step"] * (c["exchange_per_barrier_ms"] + trip)
                    print(f"{'':>8}  {'':>7}  {'':>8}  world cpu {c['cpu_s']:.1f} s, wait "
                          f"{c['barrier_wait_per_step_ms']:.2f} ms/step, exchange {c['exchange_per_barrier_ms']:.3f} "
                          f"ms/barrier x {d['barriers_per_step']}/step; barrier overhead "
                          f"{r['barrier_overhead_ms_per_step']:.2f} ms/step; {ws}", flush=True)
        if len(workers_list) > 1:
            for name, _ in trees:
                ref = next(r for r in rows if r["case"] == case and r["tree"] == name
                           and r.get("workers", "0") == workers_list[0])
                for r in rows:
                    if r["case"] == case and r["tree"] == name and r.get("workers", "0") != workers_list[0]:
                        print(f"  {case:>7} {name}: workers {r['workers']} vs {workers_list[0]}: "
                              f"{ref['loop_wall_s'] / r['loop_wall_s']:5.2f}x faster loop", flush=True)
    if len(trees) > 1:
        base = trees[0][0]
        print(f"\nspeed-up against {base} (loop wall time ratio, same run):")
        for case in cases:
            ref = next(r for r in rows if r["case"] == case and r["tree"] == base)
            for name, _ in trees[1:]:
                r = next(x for x in rows if x["case"] == case and x["tree"] == name
                         and x.get("workers", "0") == ref.get("workers", "0"))
                print(f"  {case:>7}  {name}: {ref['loop_wall_s'] / r['loop_wall_s']:5.2f}x loop, "
                      f"start-up {ref['startup_s']:.2f} -> {r['startup_s']:.2f} s")
    if args.json:
        Path(args.json).write_text(json.dumps(rows, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
