"""Rear-end matrix in the style of Euro NCAP's car-to-car rear tests, with the whole platform.

One CARMA vehicle (veh1, default settings) on the test track (``test_track``: straight,
3 lanes, 3 km, 80 mph) behind a human-driven vehicle (lead), no other traffic:

* ``stationary`` (CCRs): lead stands still far ahead;
* ``slower`` (CCRm): lead drives at 20 km/h far ahead;
* ``brake2`` .. ``brake8`` (CCRb): lead drives at the host's speed, the host follows it
  with ACC, and at ``BRAKE_AT_S`` lead brakes at 2/4/6/8 m/s^2 to a stop;
* ``cutin``: a human vehicle in the next lane, slower than the host by 20 % (at most
  4 m/s), changes into the host's lane in 2.5 s as soon as it is 0.5 s (time gap) ahead.

The host drives at the case's speed: the route's limit is lowered to it by a route
override (the track's own limit, 80 mph = 35.76 m/s, is above the car's 35 m/s top speed).
Outcome per run: collision while guidance was engaged, minimum bumper-to-bumper gap to
lead (ground truth), the guard's highest intervention level, whether guidance disengaged.

    python bench/bench_safety.py                 # the whole matrix, 10 seeds (101-110)
    python bench/bench_safety.py --quick         # 2 seeds, speeds 10, 20, 35
    python bench/bench_safety.py --cases brake8,cutin --speeds 35 --seeds 101-103 --jobs 2
    python bench/bench_safety.py --set veh1.characteristics.actuator_lag_s=1.0 --lag 1.0

Prints the matrix (collisions / runs and the smallest minimum gap per cell) to stdout and,
with ``--json``, writes every run to a file (put it under out/).
"""

from __future__ import annotations

import argparse
import json
import math
import multiprocessing
import sys
import time
from dataclasses import dataclass, field
from typing import Any

ROAD = "test_track"
ROAD_LIMIT_MPS = 80 * 0.44704
HOST_START_M = 200.0
BRAKE_AT_S = 14.0
CASES = ("stationary", "slower", "brake2", "brake4", "brake6", "brake8", "cutin")
SPEEDS = (10.0, 15.0, 20.0, 25.0, 30.0, 35.0)
SLOWER_LEAD_MPS = 20.0 / 3.6


@dataclass(frozen=True)
class Case:
    kind: str
    speed_mps: float
    seed: int
    overrides: tuple[str, ...] = ()
    lag_s: float | None = None  # the host plant's actuator lag (None: the scenario default)
    duration_s: float | None = None


@dataclass
class Outcome:
    kind: str
    speed_mps: float
    seed: int
    engaged: bool = False
    collision_engaged: bool = False
    collision_any: bool = False
    min_gap_m: float = math.inf
    min_gap_any_m: float = math.inf   # also after guidance handed over (ground truth, whole run)
    max_level: int = 0
    disengaged: bool = False
    takeover: bool = False
    message: str = ""
    wall_s: float = 0.0
    errors: list[str] = field(default_factory=list)


def _lead_gap0(kind: str, v: float) -> float:
    """Initial bumper-to-bumper gap host -> lead [m]."""
    if kind in ("stationary", "slower"):
        return 60.0 + 12.0 * v  # reached well after guidance engages (about 5 s)
    if kind == "cutin":
        return 400.0  # lead far ahead; the cutter is the hazard
    return 5.0 + 1.2 * v  # the ACC's own gap


def scenario_dict(case: Case) -> dict[str, Any]:
    """The scenario of one case, as a scenario-file mapping."""
    v, kind = case.speed_mps, case.kind
    host_dyn: dict[str, Any] = {}
    if case.lag_s is not None:
        host_dyn["actuator_lag_s"] = case.lag_s
    lead_len = 4.8
    lead_s = HOST_START_M + _lead_gap0(kind, v) + lead_len
    lead_speed = {"stationary": 0.0, "slower": SLOWER_LEAD_MPS}.get(kind, v)
    human_dyn = {"max_decel_mps2": 9.0, "actuator_lag_s": 0.0}
    lead = {"id": "lead", "type": "human", "lane": 1, "downtrack_m": lead_s, "speed_mps": lead_speed,
            "driver": {"desired_speed_mps": max(lead_speed, 0.1)}, "dynamics": human_dyn}
    vehicles = [{"id": "veh1", "type": "carma", "lane": 1, "downtrack_m": HOST_START_M, "speed_mps": v,
                 "route": ROAD, "config": {}, "dynamics": host_dyn}, lead]
    events: list[dict[str, Any]] = []
    duration = 30.0
    if kind == "stationary":
        events.append({"type": "speed_disturbance", "vehicle": "lead", "at_s": 0.0, "target_speed_mps": 0.0,
                       "change_rate_mps2": 5.0, "hold_s": 1e4})
        duration = (lead_s - HOST_START_M) / v + 12.0
    elif kind == "slower":
        duration = (lead_s - HOST_START_M) / max(v - SLOWER_LEAD_MPS, 1.0) + 12.0
    elif kind.startswith("brake"):
        rate = float(kind[len("brake"):])
        events.append({"type": "speed_disturbance", "vehicle": "lead", "at_s": BRAKE_AT_S, "target_speed_mps": 0.0,
                       "change_rate_mps2": rate, "hold_s": 1e4})
        duration = BRAKE_AT_S + v / rate + 8.0
    elif kind == "cutin":
        cut_speed = v - min(0.2 * v, 4.0)
        # 60 m ahead of the host at 8 s, when the cut-in arms; it fires at 0.5 s time gap
        start = HOST_START_M + 60.0 + 4.8 + 8.0 * (v - cut_speed)
        vehicles.append({"id": "cutter", "type": "human", "lane": 2, "downtrack_m": start,
                         "speed_mps": cut_speed, "driver": {"desired_speed_mps": cut_speed},
                         "dynamics": human_dyn})
        events.append({"type": "cut_in", "vehicle": "veh1", "cutter": "cutter", "at_s": 8.0, "time_gap_s": 0.5})
        duration = 8.0 + 60.0 / max(v - cut_speed, 1.0) + 12.0
    return {"name": f"safety_{kind}_{v:g}", "description": f"rear-end case {kind} at {v:g} m/s",
            "road": ROAD, "duration_s": case.duration_s or min(duration, 90.0), "step_s": 0.1,
            "world": {"collision_policy": "stop"}, "vehicles": vehicles, "events": events,
            "traffic": {"flows": []}}


def run_case(case: Case) -> Outcome:
    """Run one case with the full platform; ground truth decides the outcome."""
    from carma.core.node import Node
    from carma.msgs import carma_msgs, header
    from carma.session import build_session
    from carma.sim.scenario import parse_scenario

    t0 = time.perf_counter()
    out = Outcome(case.kind, case.speed_mps, case.seed)
    scenario = parse_scenario(scenario_dict(case), f"bench_safety:{case.kind}")
    runner = build_session(scenario, seed=case.seed, overrides=case.overrides)
    ctx = runner.build()
    world = runner.world_node.world
    guidance = runner.stacks["veh1"].nodes["guidance"]
    state = {"engaged": False, "ever": False, "left_s": -math.inf}

    def on_transition(tr: Any) -> None:
        state["engaged"] = tr.state.value == "ENGAGED"
        state["ever"] |= state["engaged"]
        if not state["engaged"]:
            state["left_s"] = guidance.now()
        if tr.previous.value == "ENGAGED" and not state["engaged"]:
            out.disengaged = True
            if not out.message:
                out.message = f"{tr.event.value}: {guidance.message}"

    guidance.state_machine.add_listener(on_transition)

    class Probe(Node):
        def on_configure(self) -> None:
            self.override = self.create_publisher(carma_msgs.RouteOverride, "/veh1/environment/route_overrides")
            self.create_subscription(carma_msgs.SafetyIntervention, "/veh1/guidance/safety_intervention",
                                     self._on_intervention)
            self.create_subscription(carma_msgs.SimEvent, "/sim/events", self._on_event)
            self.create_timer(0.1, self._sample)
            self.next_override_s = 0.0

        def _on_intervention(self, msg: Any) -> None:
            out.max_level = max(out.max_level, int(msg.level))

        def _on_event(self, msg: Any) -> None:
            if msg.kind_name == "collision" and "veh1" in msg.vehicle_ids:
                out.collision_any = True
                # engaged, or disengaged by the guard's own reaction to this contact moments ago
                if state["engaged"] or self.now() - state["left_s"] <= 0.5:
                    out.collision_engaged = True

        def _sample(self) -> None:
            if self.now() >= self.next_override_s and case.speed_mps < ROAD_LIMIT_MPS - 0.05:
                self.next_override_s = self.now() + 1.0  # repeated: the route may start later
                self.override.publish(carma_msgs.RouteOverride(
                    header=header(self.now()), id="bench_speed", type=carma_msgs.RouteOverride.VARIABLE_SPEED_LIMIT,
                    start_downtrack_m=0.0, end_downtrack_m=2990.0, speed_limit_mps=case.speed_mps, expiry_s=1e6,
                    source="bench_safety"))
            truths = {t.vehicle_id: t for t in world.truth()}
            host = truths.get("veh1")
            if host is None:
                return
            for other in truths.values():
                if other.vehicle_id == "veh1" or other.road_lane != host.road_lane:
                    continue
                gap = other.s_m - other.length_m - host.s_m
                if gap > -other.length_m:
                    out.min_gap_any_m = min(out.min_gap_any_m, gap)
                    if state["engaged"]:
                        out.min_gap_m = min(out.min_gap_m, gap)

    ctx.add_node(Probe, "bench_probe", "/bench")
    try:
        runner.run()
    except Exception as exc:  # one failed run must not stop the matrix
        out.errors.append(f"{type(exc).__name__}: {exc}")
    out.engaged = state["ever"]
    out.takeover = guidance.takeover_requested or out.max_level >= 2
    out.errors += list(ctx.callback_errors)[:3]
    ctx.shutdown()
    out.wall_s = time.perf_counter() - t0
    return out


def _parse_seeds(text: str) -> list[int]:
    seeds: list[int] = []
    for part in text.split(","):
        if "-" in part:
            a, b = part.split("-")
            seeds.extend(range(int(a), int(b) + 1))
        elif part:
            seeds.append(int(part))
    return seeds


def matrix_text(outcomes: list[Outcome], speeds: list[float], kinds: list[str]) -> str:
    """Rows: cases; columns: host speeds; cell: engaged collisions / runs and smallest min gap."""
    head = f"{'case':<11}" + "".join(f"{f'{v:g} m/s':>17}" for v in speeds)
    lines = [head, "-" * len(head)]
    for kind in kinds:
        row = f"{kind:<11}"
        for v in speeds:
            cell = [o for o in outcomes if o.kind == kind and o.speed_mps == v]
            if not cell:
                row += f"{'-':>17}"
                continue
            hits = sum(o.collision_engaged for o in cell)
            any_hits = sum(o.collision_any for o in cell)
            not_engaged = sum(not o.engaged for o in cell)
            gap = min(o.min_gap_any_m for o in cell)
            text = f"{hits}/{any_hits}/{len(cell)} {gap:5.1f}m" + ("!" if not_engaged else "")
            row += f"{text:>17}"
        lines.append(row)
    lines.append("cell: collisions while engaged / collisions at any time (after a hand-over too) / runs, "
                 "smallest minimum gap to the vehicle ahead over the whole run (! = a run never engaged)")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seeds", default="101-110", help="e.g. 101-110 or 101,105")
    parser.add_argument("--speeds", default=",".join(f"{v:g}" for v in SPEEDS), help="host speeds, m/s")
    parser.add_argument("--cases", default=",".join(CASES), help=f"subset of {','.join(CASES)}")
    parser.add_argument("--quick", action="store_true", help="seeds 101-102, speeds 10,20,35")
    parser.add_argument("--jobs", type=int, default=1, help="parallel processes (2 cores: 2)")
    parser.add_argument("--set", action="append", default=[], metavar="VEHICLE.KEY=VALUE",
                        help="override veh1's config, as carma sim run --set")
    parser.add_argument("--lag", type=float, default=None, help="the host plant's actuator lag [s]")
    parser.add_argument("--json", help="write every run to this file")
    parser.add_argument("--no-takeover", action="store_true",
                        help="measure the guard alone: no take-over request until guidance disengages "
                             "(the simulated operator takes over at once when asked)")
    parser.add_argument("--verbose", action="store_true", help="one line per run")
    args = parser.parse_args(argv)
    seeds = [101, 102] if args.quick else _parse_seeds(args.seeds)
    speeds = [10.0, 20.0, 35.0] if args.quick else [float(v) for v in args.speeds.split(",")]
    kinds = [k for k in args.cases.split(",") if k]
    unknown = [k for k in kinds if k not in CASES]
    if unknown:
        parser.error(f"unknown case(s) {unknown}; known: {', '.join(CASES)}")
    overrides = tuple(args.set) + (("veh1.guidance.takeover_on_intervention=false",) if args.no_takeover else ())
    cases = [Case(k, v, s, overrides, args.lag) for k in kinds for v in speeds for s in seeds]
    t0 = time.perf_counter()
    if args.jobs > 1:
        with multiprocessing.get_context("spawn").Pool(args.jobs) as pool:
            outcomes = pool.map(run_case, cases, chunksize=1)
    else:
        outcomes = [run_case(c) for c in cases]
    if args.verbose:
        for o in outcomes:
            print(f"  {o.kind:<10} {o.speed_mps:5.1f} m/s seed {o.seed}: engaged {o.engaged} collision "
                  f"{o.collision_engaged}/{o.collision_any} min gap {o.min_gap_m:.1f} m (whole run {o.min_gap_any_m:.1f} m) level {o.max_level} "
                  f"disengaged {o.disengaged} ({o.message}) {o.wall_s:.0f} s")
    print(matrix_text(outcomes, speeds, kinds))
    bad = [o for o in outcomes if o.errors]
    for o in bad[:5]:
        print(f"  errors in {o.kind} {o.speed_mps:g} m/s seed {o.seed}: {o.errors[0]}")
    levels = {}
    for o in outcomes:
        levels[o.max_level] = levels.get(o.max_level, 0) + 1
    print(f"runs {len(outcomes)}, {time.perf_counter() - t0:.0f} s wall; highest guard level per run "
          f"(0 NONE .. 4 COLLISION): {dict(sorted(levels.items()))}; disengaged after the guard: "
          f"{sum(o.disengaged for o in outcomes)}")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump([o.__dict__ for o in outcomes], fh, indent=1, default=str)
    return 1 if any(o.collision_engaged for o in outcomes) else 0


if __name__ == "__main__":
    sys.exit(main())
