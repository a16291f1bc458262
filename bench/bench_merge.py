"""Cooperative ramp merge sweep: ``ramp-merge`` and ``ihp`` over seeds.

Per scenario and seed, one row: did the merging vehicle merge (and, in ``ihp``, join the
platoon), when, its minimum time to collision around the merge, the time it was held at
the meter, how the RSU session ended, collisions in the world, and the real-time factor.
The acceptance (issue 12): merged (and joined in ``ihp``) in at least 19 of 20 seeds,
minimum time to collision at least 2 s, no collisions.

    PYTHONPATH=src python bench/bench_merge.py [--scenarios ramp-merge,ihp] [--seeds 1-20]
        [--json rows.jsonl] [--duration S]

Rows are appended to ``--json`` as they finish (one JSON object per line), so a long sweep
run in the background can be watched and resumed (rows already there are skipped).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time

from carma.session import run_session


def seeds_of(text: str) -> list[int]:
    out: list[int] = []
    for part in text.split(","):
        if "-" in part:
            a, b = part.split("-")
            out.extend(range(int(a), int(b) + 1))
        elif part:
            out.append(int(part))
    return out


def row(scenario: str, seed: int, duration: float | None) -> dict:
    t0 = time.monotonic()
    rep = run_session(scenario, seed=seed, duration_s=duration)
    wall = time.monotonic() - t0
    merges = rep.get("merges", [])
    m = merges[0] if merges else {}
    meters = rep.get("ramp_meters", {})
    events = [e["event"] for meter in meters.values() for e in meter.get("events", [])]
    ttc = m.get("min_time_to_collision_s")
    return {
        "scenario": scenario, "seed": seed, "vehicle": m.get("vehicle"), "merged": bool(m.get("success")),
        "time_s": m.get("time_s"), "min_ttc_s": ttc, "held_s": m.get("held_s"),
        "joined_platoon": bool(m.get("joined_platoon")), "rsu_events": events,
        "collisions": rep["collisions"], "sim_time_s": rep["sim_time_s"],
        "real_time_factor": round(rep["sim_time_s"] / wall, 2) if wall > 0 else None,
        "run_real_time_factor": round(rep["real_time_factor"], 2),
    }


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenarios", default="ramp-merge,ihp")
    ap.add_argument("--seeds", default="1-20")
    ap.add_argument("--json", default=None, help="append rows here (JSON lines); existing rows are skipped")
    ap.add_argument("--duration", type=float, default=None)
    a = ap.parse_args()
    done: dict[tuple[str, int], dict] = {}
    if a.json and os.path.exists(a.json):
        with open(a.json, encoding="utf-8") as f:
            for line in f:
                if line.strip():
                    r = json.loads(line)
                    done[(r["scenario"], r["seed"])] = r
    rows = []
    for scenario in a.scenarios.split(","):
        for seed in seeds_of(a.seeds):
            r = done.get((scenario, seed))
            if r is None:
                r = row(scenario, seed, a.duration)
                if a.json:
                    with open(a.json, "a", encoding="utf-8") as f:
                        f.write(json.dumps(r) + "\n")
            rows.append(r)
            print(f"{scenario:<11} seed {seed:>2}: merged {r['merged']!s:<5} joined {r['joined_platoon']!s:<5} "
                  f"t {r['time_s']} s  min ttc {r['min_ttc_s']} s  held {r['held_s']} s  "
                  f"collisions {r['collisions']}  rsu {','.join(r['rsu_events'])}  "
                  f"{r['real_time_factor']}x", flush=True)
    for scenario in a.scenarios.split(","):
        rs = [r for r in rows if r["scenario"] == scenario]
        if not rs:
            continue
        ttcs = [r["min_ttc_s"] for r in rs if r["min_ttc_s"] is not None]
        rtf = sorted(r["real_time_factor"] for r in rs if r["real_time_factor"])
        print(f"{scenario}: merged {sum(r['merged'] for r in rs)}/{len(rs)}, "
              f"joined {sum(r['joined_platoon'] for r in rs)}/{len(rs)}, "
              f"min ttc {min(ttcs) if ttcs else 'n/a'} s, collisions {sum(r['collisions'] for r in rs)}, "
              f"real-time factor median {rtf[len(rtf) // 2] if rtf else 'n/a'}x (min {rtf[0] if rtf else 'n/a'}x)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
