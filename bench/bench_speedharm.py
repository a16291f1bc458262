"""Speed harmonization: upstream speed variance with and without the server, seed by seed.

    python bench/bench_speedharm.py --seeds 1-10
    python bench/bench_speedharm.py --seeds 1-10 --jobs 2 --json /tmp/speedharm.json

Runs ``speed-harmonization`` (eight CARMA vehicles under the speed harmonization server,
reached over the simulated cellular link) and ``speed-harmonization-baseline`` (the same road,
vehicles, traffic and seed; no server, no plug-in) once per seed, measuring with
:class:`carma.report.speed_harmonization.SpeedHarmonizationMetrics` from the world's ground
truth: the local speed variance upstream of the work zone (the acceptance measure: spread
of speeds among vehicles in the same 100 m cell at the same time, 800 m before the zone),
the pooled variance, the mean speed there and the travel time across the zone; plus the
server's request counts and errors and the plug-ins' request outcomes.  Prints one line per
seed and the verdict of issue 12's acceptance: the variance is lower with the server on at
least 8 of 10 seeds.  Exit status 1 when a run collided or the acceptance fails.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from typing import Any

WITH = "speed-harmonization"
WITHOUT = "speed-harmonization-baseline"
APP = "speed_harmonization"
APP_TARGET = "carma.infrastructure.speed_harmonization.app:speed_harmonization_app"


def ensure_app_registered() -> None:
    """Make the seam's registry know the app when the installed metadata predates it (a
    checkout run with PYTHONPATH): the same table entry the package's entry point declares."""
    import carma.infrastructure.app as seam

    registry = seam._default_registry()
    if APP not in registry:
        seam._registry = seam.InfrastructureAppRegistry({**seam.BUILTIN_APPS, APP: APP_TARGET})


def run_one(scenario: str, seed: int, duration_s: float | None, server_params: dict[str, Any] | None = None
            ) -> dict[str, Any]:
    """One run: the metrics, collisions, server counters, plug-in counters, wall time.
    ``server_params`` change the server app's parameters (the "with" scenario only)."""
    ensure_app_registered()
    from carma.report.speed_harmonization import SpeedHarmonizationMetrics
    from carma.session import Session
    from carma.sim.scenario import load_scenario

    spec = load_scenario(scenario)
    if server_params:
        import dataclasses

        nodes = []
        for node in spec.infrastructure:
            apps = [dict(a, **server_params) if a.get("app") == APP else a for a in node.apps]
            nodes.append(dataclasses.replace(node, apps=apps))
        spec = dataclasses.replace(spec, infrastructure=nodes)
    session = Session(spec, seed=seed)
    metric = SpeedHarmonizationMetrics()
    session.runner.metrics.append(metric)
    ctx = session.runner.build()
    t0 = time.monotonic()
    server_node = ctx.nodes.get(f"/sh_server/{APP}")
    # Session.run shuts the context down at the end: read the server and plug-ins just before.
    plugin_counts: dict[str, int] = {}
    server: dict[str, Any] | None = None
    original_shutdown = ctx.shutdown

    def read_then_shutdown() -> None:
        nonlocal server
        if server_node is not None:
            server = server_node.report()
        for vid, stack in session.stacks.items():
            guidance = stack.nodes.get("guidance")
            manager = getattr(guidance, "plugin_manager", None)
            try:
                plugin = manager.handle("SpeedHarmonization").plugin
            except Exception:  # noqa: BLE001 - the baseline has the plug-in loaded but idle; tools may not
                plugin = None
            for key, value in getattr(plugin, "counts", {}).items():
                plugin_counts[key] = plugin_counts.get(key, 0) + value
        original_shutdown()

    ctx.shutdown = read_then_shutdown  # type: ignore[method-assign]
    report = session.run(duration_s)
    wall = time.monotonic() - t0
    sh = report["metrics"].get(metric.name, {})
    return {
        "scenario": scenario, "seed": seed, "collisions": report["collisions"], "metrics": sh,
        "server": server, "plugins": plugin_counts, "wall_s": round(wall, 1),
        "sim_s": report["sim_time_s"], "node_failures": report.get("node_failures", []),
        "callback_errors": report.get("callback_errors", [])[:5],
    }


def _seeds(text: str) -> list[int]:
    out: list[int] = []
    for part in text.split(","):
        lo, _, hi = part.partition("-")
        out.extend(range(int(lo), int(hi or lo) + 1))
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seeds", default="1-10", help="seeds, e.g. 1-10 or 1,3,5")
    parser.add_argument("--jobs", type=int, default=1, help="parallel processes (default 1)")
    parser.add_argument("--duration-s", type=float, default=None, help="run length (default: the scenario's)")
    parser.add_argument("--json", default=None, help="write every figure to this file")
    parser.add_argument("--with-scenario", default=WITH, help=f"the run with the server (default {WITH})")
    parser.add_argument("--without-scenario", default=WITHOUT, help=f"its baseline (default {WITHOUT})")
    parser.add_argument("--set", dest="server_set", action="append", default=[], metavar="KEY=VALUE",
                        help="change one server parameter of the 'with' scenario (YAML value; repeatable)")
    args = parser.parse_args(argv)
    seeds = _seeds(args.seeds)
    import yaml

    server_params = {k.strip(): yaml.safe_load(v) for k, _, v in (item.partition("=") for item in args.server_set)}
    on_name, off_name = args.with_scenario, args.without_scenario
    jobs = [(name, seed, args.duration_s, server_params if name == on_name else None)
            for seed in seeds for name in (on_name, off_name)]
    t0 = time.monotonic()
    if args.jobs > 1:
        with ProcessPoolExecutor(args.jobs) as pool:
            results = list(pool.map(run_one, *zip(*jobs)))
    else:
        results = [run_one(*job) for job in jobs]
    by = {(r["scenario"], r["seed"]): r for r in results}
    if server_params:
        print(f"server parameters changed: {server_params}")
    print(f"{'seed':>4}  {'local var on/off [m2/s2]':>26}  {'lane var on/off':>16}  {'pooled var on/off':>18}  {'mean v on/off':>14}  "
          f"{'travel on/off [s]':>18}  server req/err  lower")
    wins = 0
    collided = False
    for seed in seeds:
        on, off = by[(on_name, seed)], by[(off_name, seed)]
        m_on, m_off = on["metrics"], off["metrics"]
        lower = (m_on.get("local_speed_variance_m2ps2") is not None and m_off.get("local_speed_variance_m2ps2") is not None
                 and m_on["local_speed_variance_m2ps2"] < m_off["local_speed_variance_m2ps2"])
        wins += lower
        collided |= bool(on["collisions"] or off["collisions"])
        srv = on["server"] or {}
        print(f"{seed:>4}  {m_on.get('local_speed_variance_m2ps2')!s:>12} / {m_off.get('local_speed_variance_m2ps2')!s:<11}"
              f"  {m_on.get('lane_speed_variance_m2ps2')!s:>7} / {m_off.get('lane_speed_variance_m2ps2')!s:<7}"
              f"  {m_on.get('pooled_speed_variance_m2ps2')!s:>8} / {m_off.get('pooled_speed_variance_m2ps2')!s:<7}"
              f"  {m_on.get('mean_speed_mps')!s:>6} / {m_off.get('mean_speed_mps')!s:<5}"
              f"  {m_on.get('travel_time_s')!s:>8} / {m_off.get('travel_time_s')!s:<7}"
              f"  {srv.get('requests_total', 0):>6}/{srv.get('errors_total', 0):<5}"
              f"  {'yes' if lower else 'no'}"
              f"{'  COLLISION' if on['collisions'] or off['collisions'] else ''}")
    lane_wins = sum(1 for seed in seeds
                    if (by[(on_name, seed)]["metrics"].get("lane_speed_variance_m2ps2") or 1e9)
                    < (by[(off_name, seed)]["metrics"].get("lane_speed_variance_m2ps2") or -1.0))
    need = (8 * len(seeds) + 9) // 10
    ok = wins >= need and not collided
    wall = time.monotonic() - t0
    sim = sum(r["sim_s"] for r in results)
    print(f"lower local speed variance with the server on {wins} of {len(seeds)} seeds "
          f"(acceptance: >= {need}): {'PASS' if ok else 'FAIL'}")
    plug = {}
    for r in results:
        for k, v in r["plugins"].items():
            plug[k] = plug.get(k, 0) + v
    print(f"(per-lane cells: lower with the server on {lane_wins} of {len(seeds)} seeds; not the acceptance measure)")
    print(f"plug-in requests over the 'on' runs: {plug}")
    print(f"{len(results)} runs, {sim:.0f} s simulated in {wall:.0f} s wall ({sim / wall:.2f}x real time, "
          f"{args.jobs} job(s))")
    if args.json:
        with open(args.json, "w", encoding="utf-8") as fh:
            json.dump(results, fh, indent=1)
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
