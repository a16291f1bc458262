"""``carma sim run|list``: run a scenario headless and report."""

from __future__ import annotations

import json
from pathlib import Path



def register(sub) -> None:
    parser = sub.add_parser("sim", help="run simulated scenarios")
    verbs = parser.add_subparsers(dest="sim_verb", metavar="ACTION", required=True)
    run = verbs.add_parser("run", help="run a scenario (a shipped name or a YAML file)")
    run.add_argument("scenario", help="scenario name (see 'carma sim list') or path")
    run.add_argument("--duration", type=float, help="simulated seconds (default: the scenario's)")
    run.add_argument("--seed", type=int, default=1, help="random seed (default 1)")
    run.add_argument("--step", type=float, help="world step in seconds (default: the scenario's)")
    run.add_argument("--report", help="write the JSON report to this file")
    run.add_argument("--log", help="write the platform log to this file")
    run.add_argument("--set", action="append", default=[], metavar="VEHICLE.KEY=VALUE",
                     help="override a CARMA vehicle's config, e.g. veh1.guidance.max_accel_mps2=1.5")
    run.add_argument("--no-platform", action="store_true",
                     help="world only: CARMA vehicles are driven by their simulated humans")
    run.add_argument("--realtime", action="store_true",
                     help="follow the wall clock instead of running as fast as possible")
    run.add_argument("--transport", choices=("inproc", "zenoh"), default="inproc",
                     help="inproc (default) or zenoh, so that other processes can tap the topics")
    run.add_argument("--zenoh-listen", default="tcp/127.0.0.1:7447", metavar="ENDPOINT",
                     help="with --transport zenoh: where this run listens (default %(default)s)")
    run.set_defaults(func=run_scenario)
    lst = verbs.add_parser("list", help="list shipped scenarios")
    lst.set_defaults(func=list_scenarios)


def list_scenarios(args) -> int:
    from carma.sim.runner import load_scenario
    from carma.sim.scenario import scenario_names

    for name in scenario_names():
        scenario = load_scenario(name)
        first = (scenario.description or "").strip().splitlines()
        print(f"{name:<22} {first[0] if first else ''}")
    return 0


def run_scenario(args) -> int:
    from carma.session import run_session

    options = {"listen": [args.zenoh_listen], "connect": []} if args.transport == "zenoh" else None
    report = run_session(args.scenario, seed=args.seed, duration_s=args.duration, step_s=args.step,
                         overrides=args.set, platform=not args.no_platform, log_file=args.log,
                         realtime=args.realtime, transport=args.transport, transport_options=options)
    if args.report:
        path = Path(args.report)
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps(report, indent=2) + "\n")
    print(summary_text(report, args.report))
    return 0


def summary_text(report: dict, report_path: str | None) -> str:
    lines = [
        f"scenario {report['scenario']} (seed {report['seed']}): {report['sim_time_s']:.1f} s simulated "
        f"in {report['wall_time_s']:.1f} s ({report['real_time_factor']:.1f}x real time), "
        f"collisions {report['collisions']}",
    ]
    for vid, v in sorted(report["vehicles"].items()):
        line = f"  {vid:<10} {v['distance_m']:8.1f} m  mean {v['mean_speed_mps']:5.2f} m/s"
        if "guidance_engaged_s" in v:
            def fmt(key, spec):
                value = v.get(key)
                return "n/a" if value is None else format(value, spec)
            line += (f"  engaged {fmt('guidance_engaged_s', '.1f')} s"
                     f"  speed rms {fmt('speed_tracking_rms_mps', '.2f')} m/s"
                     f"  accel max {fmt('max_accel_mps2', '.2f')}/-{fmt('max_decel_mps2', '.2f')} m/s^2"
                     f"  min ttc {fmt('min_time_to_collision_s', '.1f')} s"
                     f"  downtrack rms {fmt('downtrack_error_rms_m', '.2f')} m"
                     f"  lane ok {fmt('lane_index_correct_fraction', '.3f')}")
        lines.append(line)
        mob = v.get("mobility") or {}
        changes = sum(1 for c in v.get("lane_changes", []) if c["event"] == "lane_change_completed")
        if any(mob.values()) or changes:
            lines.append(f"  {'':<10} mobility: {mob.get('requests_sent', 0)} requests sent "
                         f"({mob.get('acks_received', 0)} ACK, {mob.get('nacks_received', 0)} NACK received), "
                         f"{mob.get('requests_received', 0)} received ({mob.get('nacks_sent', 0)} NACKed); "
                         f"lane changes {changes}; planners {', '.join(v.get('plans_by_planner', {}))}")
    radio = report.get("radio", {})
    if radio.get("dsrc_sent"):
        lines.append(f"  radio: dsrc {radio['dsrc_received']} received / {radio['dsrc_sent']} sent")
    if report.get("callback_errors"):
        lines.append(f"  callback errors: {len(report['callback_errors'])} (see the report)")
    if report_path:
        lines.append(f"report: {report_path}")
    return "\n".join(lines)
