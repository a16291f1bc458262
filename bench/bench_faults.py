"""Fault matrix on freeway_idm: each fault x seeds, with the leader braking while the fault is active.

Every case is freeway_idm (veh1 behind a human-driven lead car, IDM/MOBIL traffic) built in code
with one fault, timed so that the lead's braking (a speed_disturbance from 25 m/s down to
``--lead-target`` m/s at ``--lead-decel`` m/s^2, at ``--brake-at`` s) happens while the fault is
active (the fault starts ``--lead-ahead`` s before the braking).  Faults:

    none               no fault (the reference)
    radar_off          radar driver disabled in the config (veh1.drivers.radar.enabled=false)
    radar_fault        radar reports FAULT from the fault time to the end
    radar_dropout_5s   radar delivers nothing for 5 s
    radar_pd_0.3       radar detection probability 0.3 for the whole run
    gnss_dropout_5s    GNSS delivers nothing for 5 s
    gnss_dropout_30s   GNSS delivers nothing for 30 s
    controller_fault   longitudinal controller reports FAULT to the end
    steering_fault     (fake) steering driver reports FAULT to the end
    radio_off          DSRC and cellular lose every frame to the end (radio_degradation extra_loss 1.0)

For each run the report JSON (carma.session) gives collisions and time to collision; a small
collector added to the run measures the rest from topics: the minimum bumper-to-bumper gap to
the vehicle ahead in veh1's lane (ground truth, /veh1/sim/surroundings), and the reactions after
the fault -- capabilities lost and restored (/veh1/interface_manager/capabilities), system
alerts, guidance state changes, take-over requests (/veh1/guidance/state, /veh1/ui/instructions)
and forward-collision-guard interventions (/veh1/guidance/safety_intervention) -- each with its
time after the fault.  Prints the matrix (fault x seed: collisions, min gap, first reaction and
its delay) and, with --json, writes every run's figures.

    PYTHONPATH=src .venv/bin/python bench/bench_faults.py --quick
    PYTHONPATH=src .venv/bin/python bench/bench_faults.py --seeds 101-110 --jobs 2 --json out/faults.json
"""

from __future__ import annotations

import argparse
import copy
import json
import math
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from carma import msgs
from carma.core.node import Node
from carma.msgs import carma_msgs

FAULTS = ("none", "radar_off", "radar_fault", "radar_dropout_5s", "radar_pd_0.3", "gnss_dropout_5s",
          "gnss_dropout_30s", "controller_fault", "steering_fault", "radio_off")
SCENARIO = "freeway_idm"
HOST = "veh1"
LANE_HALF_WIDTH_M = 1.85


# ------------------------------------------------------------------ scenarios
def fault_case(fault: str, fault_at_s: float) -> tuple[list[dict], dict]:
    """(extra scenario events, veh1 config) for one fault."""
    config: dict[str, Any] = {}
    events: list[dict] = []

    def driver_fault(device: str, kind: str, duration_s: float = 0.0) -> None:
        events.append({"type": "driver_fault", "vehicle": HOST, "at_s": fault_at_s, "device": device,
                       "kind": kind, "duration_s": duration_s})

    if fault == "none":
        pass
    elif fault == "radar_off":
        config = {"drivers": {"radar": {"enabled": False}}}
    elif fault == "radar_fault":
        driver_fault("radar", "fault")
    elif fault == "radar_dropout_5s":
        driver_fault("radar", "dropout", 5.0)
    elif fault == "radar_pd_0.3":
        config = {"drivers": {"radar": {"params": {"radar": {"detection_probability": 0.3}}}}}
    elif fault == "gnss_dropout_5s":
        driver_fault("gnss", "dropout", 5.0)
    elif fault == "gnss_dropout_30s":
        driver_fault("gnss", "dropout", 30.0)
    elif fault == "controller_fault":
        driver_fault("controller", "fault")
    elif fault == "steering_fault":
        driver_fault("steering", "fault")
    elif fault == "radio_off":
        events.append({"type": "radio_degradation", "at_s": fault_at_s, "duration_s": 1000.0,
                       "extra_loss": 1.0, "nodes": [HOST], "channel": "all"})
    else:
        raise SystemExit(f"unknown fault {fault!r}; known: {', '.join(FAULTS)}")
    return events, config


def build_scenario(fault: str, args: argparse.Namespace) -> Any:
    """freeway_idm with the lead braking at ``brake_at`` and ``fault`` starting before it."""
    from carma.core.params import load_yaml
    from carma.sim.scenario import SCENARIOS_DIR, parse_scenario

    path = SCENARIOS_DIR / f"{SCENARIO}.yaml"
    data = copy.deepcopy(load_yaml(path, what="scenario file"))
    fault_at = args.brake_at - args.lead_ahead
    events = [e for e in data.get("events", []) if e.get("type") != "speed_disturbance"]
    events.append({"type": "speed_disturbance", "vehicle": "lead", "at_s": args.brake_at,
                   "target_speed_mps": args.lead_target, "change_rate_mps2": args.lead_decel,
                   "hold_s": 10.0, "return_rate_mps2": 1.0, "return_speed_mps": 25.0})
    extra, config = fault_case(fault, fault_at)
    data["events"] = events + extra
    data["duration_s"] = args.duration
    for vehicle in data["vehicles"]:
        if vehicle["id"] == HOST:
            vehicle["config"] = {**vehicle.get("config", {}), **config}
    return parse_scenario(data, f"{path} + fault {fault}")


# ------------------------------------------------------------------ measurement
class _ObserverNode(Node):
    def on_configure(self) -> None:
        owner: FaultObserver = self.params["owner"]
        v = f"/{HOST}"
        self.create_subscription(carma_msgs.SimObjectList, f"{v}/sim/surroundings", owner.on_surroundings)
        self.create_subscription(carma_msgs.SimVehicleTruth, f"{v}/sim/truth", owner.on_truth)
        self.create_subscription(carma_msgs.SystemCapability, f"{v}/interface_manager/capabilities",
                                 owner.on_capability)
        self.create_subscription(carma_msgs.SystemAlert, f"{v}/system_alert", owner.on_alert)
        self.create_subscription(carma_msgs.GuidanceState, f"{v}/guidance/state", owner.on_guidance)
        self.create_subscription(carma_msgs.UiInstruction, f"{v}/ui/instructions", owner.on_instruction)
        self.create_subscription(carma_msgs.SafetyIntervention, f"{v}/guidance/safety_intervention",
                                 owner.on_intervention)


_ALERT_NAMES = {1: "CAUTION", 2: "WARNING", 3: "FATAL", 4: "NOT_READY", 5: "DRIVERS_READY", 6: "SHUTDOWN"}
_CAPS = ("position", "forward_sensing", "lon_control", "lat_control", "v2x", "cellular")


@dataclass
class FaultObserver:
    """A metric collector (attach, finish) for one run: gap and reactions after ``fault_at_s``."""

    fault_at_s: float
    name: str = "faults"
    host_length_m: float = 4.8
    min_gap_m: float = math.inf
    min_gap_at_s: float | None = None
    reactions: list[tuple[float, str]] = field(default_factory=list)
    _caps: dict[str, bool] = field(default_factory=dict)
    _state: str = ""
    _takeover: bool = False
    _interventions: int = 0
    _blocker: str = ""
    _engaged_s: float = 0.0
    _last_state_s: float | None = None
    _at_fault_noted: bool = False

    def attach(self, ctx: Any) -> None:
        ctx.add_node(_ObserverNode, "fault_observer", f"/{HOST}/report", {"owner": self})

    def _react(self, t: float, what: str) -> None:
        if t >= self.fault_at_s - 1e-9:
            self.reactions.append((round(t - self.fault_at_s, 3), what))

    def on_truth(self, msg: Any) -> None:
        self.host_length_m = float(msg.length_m) or self.host_length_m

    def on_surroundings(self, msg: Any) -> None:
        t = msgs.to_seconds(msg.header.stamp)
        for o in msg.objects:
            if o.x_m > 0.0 and abs(o.y_m) < LANE_HALF_WIDTH_M:
                gap = o.x_m - 0.5 * (o.length_m + self.host_length_m)
                if gap < self.min_gap_m:
                    self.min_gap_m, self.min_gap_at_s = gap, t

    def on_capability(self, msg: Any) -> None:
        t = msgs.to_seconds(msg.header.stamp)
        if not self._at_fault_noted and t >= self.fault_at_s - 1e-9:
            self._at_fault_noted = True      # what was already missing when the fault struck
            for cap in _CAPS:
                if self._caps.get(cap) is False:
                    why = next((r for r in msg.reasons if r.startswith(cap)), "")
                    self._react(self.fault_at_s, f"capability {cap} lost before the fault ({why})")
        for cap in _CAPS:
            value = bool(getattr(msg, cap))
            before = self._caps.get(cap)
            if before is not None and before != value:
                why = next((r for r in msg.reasons if r.startswith(cap)), "")
                self._react(t, f"capability {cap} {'available' if value else 'lost'}"
                            + (f" ({why})" if why and not value else ""))
            self._caps[cap] = value

    def on_alert(self, msg: Any) -> None:
        if msg.type in (1, 2, 3, 6):
            self._react(msgs.to_seconds(msg.header.stamp),
                        f"{_ALERT_NAMES.get(msg.type, msg.type)} alert: {msg.description}")

    def on_guidance(self, msg: Any) -> None:
        t = msgs.to_seconds(msg.header.stamp)
        name = msg.state_name
        if self._last_state_s is not None and self._state == "ENGAGED":
            self._engaged_s += max(0.0, t - self._last_state_s)
        self._last_state_s = t
        if self._state and name != self._state:
            self._react(t, f"guidance {self._state} -> {name}" + (f" ({msg.message})" if msg.message else ""))
        self._state = name
        takeover = bool(getattr(msg, "takeover_requested", False))
        if takeover and not self._takeover:
            self._react(t, "take-over requested")
        self._takeover = takeover
        blocker = getattr(msg, "engage_blocker", "")
        if blocker and blocker != self._blocker:
            self._react(t, f"engage blocked: {blocker}")
        self._blocker = blocker

    def on_instruction(self, msg: Any) -> None:
        if msg.action == carma_msgs.UiInstruction.ACTION_TAKE_CONTROL:
            self._react(msgs.to_seconds(msg.header.stamp), f"operator told to take control: {msg.msg}")

    def on_intervention(self, msg: Any) -> None:
        if msg.level >= 1 and self._interventions == 0:
            self._react(msgs.to_seconds(msg.header.stamp), f"safety guard level {msg.level}: {msg.reason}")
        self._interventions += int(msg.level >= 1)

    def finish(self) -> dict:
        return {
            "min_gap_m": None if math.isinf(self.min_gap_m) else round(self.min_gap_m, 2),
            "min_gap_at_s": self.min_gap_at_s,
            "reactions": self.reactions,
            "final_state": self._state,
            "guard_interventions": self._interventions,
        }


#: Reactions of the vehicle (what it did), in preference to what it noticed.
_ACTS = ("guidance ", "take-over", "operator told", "safety guard", "engage blocked")


def first_reaction(reactions: list[tuple[float, str]]) -> tuple[float | None, str]:
    """The first thing the vehicle did about the fault (else the first thing it noticed)."""
    for t, what in reactions:
        if what.startswith(_ACTS):
            return t, what
    for t, what in reactions:
        if "lost" in what or what.startswith(("WARNING", "FATAL", "SHUTDOWN")):
            return t, what
    return (reactions[0][0], reactions[0][1]) if reactions else (None, "none")


def run_case(case: tuple[str, int, dict]) -> dict:
    fault, seed, options = case
    args = argparse.Namespace(**options)
    from carma.session import build_session

    scenario = build_scenario(fault, args)
    runner = build_session(scenario, seed=seed)
    observer = FaultObserver(fault_at_s=args.brake_at - args.lead_ahead)
    runner.metrics.append(observer)
    start = time.perf_counter()
    report = runner.run(args.duration)
    for metric in runner.vehicle_metrics:
        report["vehicles"].setdefault(metric.vehicle_id, {}).update(metric.finish())
    if runner.ctx is not None:
        runner.ctx.shutdown()
    host = report["vehicles"].get(HOST, {})
    faults = report["metrics"]["faults"]
    when, what = first_reaction(faults["reactions"])
    return {
        "fault": fault, "seed": seed, "collisions": report["collisions"],
        "min_gap_m": faults["min_gap_m"], "min_ttc_s": host.get("min_time_to_collision_s"),
        "engaged_s": host.get("guidance_engaged_s"), "final_state": faults["final_state"],
        "first_reaction": what, "first_reaction_after_s": when, "reactions": faults["reactions"],
        "guard_interventions": faults["guard_interventions"],
        "node_failures": [list(f) for f in runner.ctx.failures] if runner.ctx else [],
        "wall_s": round(time.perf_counter() - start, 1),
    }


def parse_seeds(text: str) -> list[int]:
    out: list[int] = []
    for part in text.split(","):
        if "-" in part:
            a, b = part.split("-")
            out.extend(range(int(a), int(b) + 1))
        elif part:
            out.append(int(part))
    return out


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", default="101-110", help="e.g. 101-110 or 101,105")
    parser.add_argument("--faults", default=",".join(FAULTS), help="comma-separated subset")
    parser.add_argument("--quick", action="store_true", help="2 seeds, 60 s runs")
    parser.add_argument("--jobs", type=int, default=1, help="parallel processes")
    parser.add_argument("--duration", type=float, default=80.0, help="simulated seconds per run")
    parser.add_argument("--brake-at", type=float, default=40.0, help="lead starts braking (s)")
    parser.add_argument("--lead-ahead", type=float, default=2.0, help="fault starts this long before (s)")
    parser.add_argument("--lead-target", type=float, default=12.0, help="lead brakes to this speed (m/s)")
    parser.add_argument("--lead-decel", type=float, default=3.0, help="lead's deceleration (m/s^2)")
    parser.add_argument("--json", default="", help="write every run's figures here (e.g. out/faults.json)")
    parser.add_argument("--verbose", action="store_true", help="print every reaction of every run")
    args = parser.parse_args()
    seeds = parse_seeds(args.seeds)
    if args.quick:
        seeds, args.duration = seeds[:2], min(args.duration, 60.0)
    faults = [f for f in args.faults.split(",") if f]
    for fault in faults:
        fault_case(fault, 0.0)        # unknown names fail before anything runs
    options = {k: getattr(args, k) for k in ("duration", "brake_at", "lead_ahead", "lead_target", "lead_decel")}
    cases = [(fault, seed, options) for fault in faults for seed in seeds]
    print(f"{len(cases)} runs: {len(faults)} faults x seeds {seeds}; fault at {args.brake_at - args.lead_ahead:g} s, "
          f"lead brakes 25 -> {args.lead_target:g} m/s at {args.lead_decel:g} m/s^2 at {args.brake_at:g} s",
          flush=True)
    start = time.perf_counter()
    if args.jobs > 1:
        with ProcessPoolExecutor(args.jobs) as pool:
            results = list(pool.map(run_case, cases))
    else:
        results = [run_case(c) for c in cases]
    print_matrix(results, faults, seeds, args.verbose)
    print(f"wall {time.perf_counter() - start:.0f} s")
    if args.json:
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(json.dumps(results, indent=1))
        print(f"runs: {args.json}")
    return 1 if any(r["collisions"] for r in results) else 0


def print_matrix(results: list[dict], faults: list[str], seeds: list[int], verbose: bool) -> None:
    by = {(r["fault"], r["seed"]): r for r in results}
    print(f"\n{'fault':18s} {'seed':>4s} {'coll':>4s} {'min gap':>8s} {'ttc':>6s} {'engaged':>8s} "
          f"{'final':>13s}  first reaction (s after fault)")
    for fault in faults:
        for seed in seeds:
            r = by[(fault, seed)]
            gap = "-" if r["min_gap_m"] is None else f"{r['min_gap_m']:.1f} m"
            ttc = "-" if r["min_ttc_s"] is None else f"{r['min_ttc_s']:.1f}"
            when = "" if r["first_reaction_after_s"] is None else f"+{r['first_reaction_after_s']:.1f} s "
            print(f"{fault:18s} {seed:4d} {r['collisions']:4d} {gap:>8s} {ttc:>6s} "
                  f"{(r['engaged_s'] or 0):7.1f}s {r['final_state']:>13s}  {when}{r['first_reaction'][:90]}")
            if verbose:
                for t, what in r["reactions"]:
                    print(f"{'':24s}+{t:6.2f} s  {what[:110]}")
    print(f"\n{'fault':18s} {'runs':>4s} {'with collision':>14s} {'min gap':>8s}")
    for fault in faults:
        rs = [by[(fault, s)] for s in seeds]
        gaps = [r["min_gap_m"] for r in rs if r["min_gap_m"] is not None]
        print(f"{fault:18s} {len(rs):4d} {sum(1 for r in rs if r['collisions']):14d} "
              f"{(min(gaps) if gaps else float('nan')):7.1f}m")


if __name__ == "__main__":
    sys.exit(main())
