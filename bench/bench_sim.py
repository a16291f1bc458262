"""Simulation speed with about 100 non-connected vehicles (real-time factor).

Runs the shipped ``bench_traffic_100`` scenario (IDM/MOBIL traffic on the three-lane
freeway, entry flows keeping about 100 vehicles on the road) four ways:

* ``world``: ``World.step`` alone (the vectorised physics, traffic, collisions), at a 0.1 s
  and a 0.05 s step;
* ``node``: the world on the node runtime with the scenario runner, publishing
  ``/sim/world_state`` (every vehicle's truth) at 10 Hz, at a 0.1 s and a 0.05 s step.

Each case runs in its own Python process.  The real-time factor is simulated seconds per
wall-clock second of the loop (``time.perf_counter``); the CPU seconds of the loop
(``time.process_time``) are printed beside it, because on a shared machine the wall time
mostly measures the other jobs.  ``--src NAME=DIR`` (repeatable) measures other source
trees in the same run, interleaved case by case, and prints the CPU ratio to the first
tree; ``--repeat N`` keeps the fastest of N runs of each case.  ``--write`` writes the
Markdown section to out/bench_sim.md (for docs/BENCHMARKS.md).

    PYTHONPATH=src .venv/bin/python bench/bench_sim.py [--duration 300] [--seed 1] [--write]
    .venv/bin/python bench/bench_sim.py --src old=/tmp/base/src --src new=src --duration 60 --repeat 3
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import platform
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SCENARIO = "bench_traffic_100"
GOAL_RTF = 10.0  # 100 vehicles at 0.1 s, world node included, at least 10x real time
CASES = (("world", 0.1), ("world", 0.05), ("node", 0.1), ("node", 0.05))

# Runs inside the measured process: only long-standing public API (build_world,
# load_scenario, ScenarioRunner), so that older source trees run it too.
WORKER = r"""
import json, sys, time
kind, step_s, duration_s, seed = sys.argv[1], float(sys.argv[2]), float(sys.argv[3]), int(sys.argv[4])
from carma.sim.scenario import build_world, load_scenario
scenario = load_scenario(sys.argv[5])
steps = int(round(duration_s / step_s))
counts = []
if kind == "world":
    world = build_world(scenario, seed, step_s)
    t0, c0 = time.perf_counter(), time.process_time()
    for _ in range(steps):
        world.step(step_s)
        counts.append(len(world.vehicle_ids))
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
else:
    from carma.sim.runner import ScenarioRunner
    runner = ScenarioRunner(scenario, seed=seed, step_s=step_s)
    runner.build()
    world = runner.world_node.world
    t0, c0 = time.perf_counter(), time.process_time()
    runner.ctx.spin_for(duration_s)
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    counts.append(len(world.vehicle_ids))
    steps = world.steps
    runner.ctx.shutdown()
print(json.dumps({"wall_s": wall, "cpu_s": cpu, "steps": steps, "vehicles_mean": sum(counts) / len(counts),
                  "vehicles_min": min(counts), "vehicles_max": max(counts),
                  "collisions": world.collision_count}))
"""


def run_case(src: Path, kind: str, step_s: float, duration_s: float, seed: int) -> dict:
    """One case in a fresh interpreter with ``src`` first on the path."""
    env = dict(os.environ, PYTHONPATH=str(src), PYTHONHASHSEED="0")
    proc = subprocess.run([sys.executable, "-c", WORKER, kind, str(step_s), str(duration_s), str(seed),
                           SCENARIO], env=env, capture_output=True, text=True, check=False)
    if proc.returncode != 0:
        tail = (proc.stderr.strip().splitlines() or ["no output"])[-1]
        raise SystemExit(f"bench_sim: case {kind} {step_s} s with {src} failed (exit {proc.returncode}): {tail}")
    return json.loads(proc.stdout.strip().splitlines()[-1])


def case_name(kind: str, step_s: float) -> str:
    if kind == "world":
        return f"world, {step_s} s step"
    return f"world node + runner, {step_s} s step, world_state 10 Hz"


def machine() -> str:
    cpu = platform.processor() or "unknown CPU"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return f"{cpu}, {os.cpu_count()} logical CPUs, {platform.system()} {platform.release()}, Python {platform.python_version()}"


def parse_trees(items: list[str], parser: argparse.ArgumentParser) -> list[tuple[str, Path]]:
    trees = []
    for item in items or [f"this={ROOT / 'src'}"]:
        name, sep, path = item.partition("=")
        if not sep or not name or not Path(path).is_dir():
            parser.error(f"--src {item!r}: expected NAME=DIR with an existing directory")
        trees.append((name, Path(path).resolve()))
    return trees


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=300.0, help="simulated seconds per case")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--repeat", type=int, default=1, help="runs per case and tree; the fastest (CPU) is kept")
    ap.add_argument("--src", action="append", default=[], metavar="NAME=DIR",
                    help="source tree(s) to measure (default: this checkout's src)")
    ap.add_argument("--write", action="store_true", help="write the Markdown section to out/bench_sim.md")
    args = ap.parse_args(argv)
    if args.duration <= 0.0 or args.repeat < 1:
        ap.error("--duration must be positive and --repeat at least 1")
    trees = parse_trees(args.src, ap)
    results: dict[tuple[str, str, float], dict] = {}
    for kind, step_s in CASES:
        for _ in range(args.repeat):
            for name, src in trees:  # interleaved: the trees see the same machine state
                r = run_case(src, kind, step_s, args.duration, args.seed)
                best = results.get((name, kind, step_s))
                if best is None or r["cpu_s"] < best["cpu_s"]:
                    results[(name, kind, step_s)] = r
                print(f"  {name}: {case_name(kind, step_s)}: {r['cpu_s']:.2f} s CPU, {r['wall_s']:.2f} s wall",
                      file=sys.stderr, flush=True)
    first = trees[0][0]
    header = ("| tree | case | simulated s | CPU s | wall s | real-time factor (wall) | CPU ms / step | "
              f"CPU vs {first} | vehicles (mean, min..max) | collisions |")
    rows = [header, "|---|---|---|---|---|---|---|---|---|---|"]
    for kind, step_s in CASES:
        for name, _ in trees:
            r = results[(name, kind, step_s)]
            base = results[(first, kind, step_s)]
            veh = (f"{r['vehicles_mean']:.0f} ({r['vehicles_min']}..{r['vehicles_max']})" if kind == "world"
                   else f"{r['vehicles_max']} at the end")
            rows.append(f"| {name} | {case_name(kind, step_s)} | {args.duration:.0f} | {r['cpu_s']:.2f} | "
                        f"{r['wall_s']:.2f} | {args.duration / r['wall_s']:.1f}x | "
                        f"{1e3 * r['cpu_s'] / r['steps']:.2f} | {r['cpu_s'] / base['cpu_s']:.2f} | {veh} | "
                        f"{r['collisions']} |")
    table = "\n".join(rows)
    print(table)
    last = trees[-1][0]
    node_rtf = args.duration / results[(last, "node", 0.1)]["wall_s"]
    verdict = "meets" if node_rtf >= GOAL_RTF else "MISSES"
    print(f"goal ({last}): world node at 0.1 s >= {GOAL_RTF:.0f}x real time: {verdict} ({node_rtf:.1f}x)")
    if args.write:
        now = datetime.datetime.now().astimezone().strftime("%Y-%m-%d %H:%M %Z")
        text = f"""# Simulator benchmark (carma.sim)

Simulation speed with about 100 non-connected IDM/MOBIL vehicles on the three-lane
freeway (scenario `{SCENARIO}`, seed {args.seed}), {args.duration:.0f} simulated seconds per
case, fastest of {args.repeat} run(s).  Real-time factor = simulated s / wall s.

Measured {now} on {machine()}.

{table}

Goal: the world node at a 0.1 s step runs at least {GOAL_RTF:.0f}x real time with 100 vehicles:
**{verdict}** ({node_rtf:.1f}x).  The world node case includes building and publishing
`/sim/world_state` (100 `SimVehicleTruth`) every step.  The machine was shared with other
jobs, so wall figures vary run to run; CPU seconds and the ratios between trees measured in
the same run are the figures to compare.

Reproduce:

    .venv/bin/python bench/bench_sim.py --duration {args.duration:.0f} --seed {args.seed} --repeat {args.repeat} --write
"""
        path = ROOT / "out" / "bench_sim.md"
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text, encoding="utf-8")
        print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
