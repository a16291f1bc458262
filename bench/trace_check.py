"""Deterministic-trace check: run the shipped scenarios and compare their reports (keys
that hold wall-clock figures removed) with the reports of another commit.

    git worktree add /tmp/before <commit>
    PYTHONPATH=/tmp/before/src python bench/trace_check.py --write out/before.json --seeds 1-5 --duration 60
    PYTHONPATH=src             python bench/trace_check.py --check out/before.json --seeds 1-5 --duration 60

``--check`` prints "identical" or the differing keys (``path: before -> after``) per
scenario and seed, and exits 1 when any differ.  A refactor must print "identical"
everywhere; a behaviour change explains each difference.  Options: ``--scenarios a,b``
(default: every shipped scenario), ``--seeds 1,2`` or ``1-5``, ``--duration`` (simulated s).
Only public API is used (``carma.session.run_session``), so older trees run it too.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from typing import Any

#: Report keys holding wall-clock figures (they differ between any two runs).
WALL_CLOCK_WORDS = ("wall", "real_time", "realtime", "planning_time", "perf", "rss", "elapsed")


def clean(value: Any) -> Any:
    """The report without wall-clock keys, JSON-comparable (non-finite floats as text)."""
    if isinstance(value, dict):
        return {k: clean(v) for k, v in value.items() if not any(w in k.lower() for w in WALL_CLOCK_WORDS)}
    if isinstance(value, list):
        return [clean(v) for v in value]
    if isinstance(value, float) and not math.isfinite(value):
        return repr(value)
    return value


def diff(before: Any, after: Any, path: str = "") -> list[str]:
    """Every differing leaf as ``path: before -> after``."""
    if isinstance(before, dict) and isinstance(after, dict):
        out: list[str] = []
        for key in sorted(set(before) | set(after)):
            if key not in before or key not in after:
                out.append(f"{path}/{key}: only {'before' if key in before else 'after'}")
            else:
                out += diff(before[key], after[key], f"{path}/{key}")
        return out
    if isinstance(before, list) and isinstance(after, list) and len(before) == len(after):
        out = []
        for i, (x, y) in enumerate(zip(before, after)):
            out += diff(x, y, f"{path}[{i}]")
        return out
    return [] if before == after else [f"{path}: {before!r} -> {after!r}"]


def _seeds(text: str) -> list[int]:
    seeds: list[int] = []
    for part in text.split(","):
        lo, sep, hi = part.partition("-")
        seeds.extend(range(int(lo), int(hi) + 1) if sep else [int(lo)])
    return seeds


def main(argv: list[str] | None = None) -> int:
    from carma.session import run_session
    from carma.sim.scenario import scenario_names

    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    mode = parser.add_mutually_exclusive_group(required=True)
    mode.add_argument("--write", metavar="FILE", help="run and write the reports")
    mode.add_argument("--check", metavar="FILE", help="run and compare with the reports in FILE")
    parser.add_argument("--scenarios", default=",".join(scenario_names()))
    parser.add_argument("--seeds", default="1,2")
    parser.add_argument("--duration", type=float, default=30.0, help="simulated s per run")
    args = parser.parse_args(argv)
    before = None
    if args.check:
        with open(args.check) as fh:  # read first: a bad path fails before the runs
            before = json.load(fh)["runs"]
    runs = {}
    for name in args.scenarios.split(","):
        for seed in _seeds(args.seeds):
            report = run_session(name, seed=seed, duration_s=args.duration)
            runs[f"{name}:{seed}"] = clean(json.loads(json.dumps(report, default=str)))
            print(f"ran {name} seed {seed}", file=sys.stderr, flush=True)
    if args.write:
        with open(args.write, "w") as fh:
            json.dump({"duration_s": args.duration, "runs": runs}, fh, indent=1, sort_keys=True)
        return 0
    differing = 0
    for key, report in runs.items():
        if key not in before:
            print(f"{key}: not in {args.check}")
            continue
        found = diff(before[key], report)
        differing += bool(found)
        print(f"{key}: identical" if not found else f"{key}: {len(found)} differences")
        for line in found[:15]:
            print("   ", line)
    return 1 if differing else 0


if __name__ == "__main__":
    sys.exit(main())
