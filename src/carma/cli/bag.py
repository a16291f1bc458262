"""``carma bag record|info|play|export|replay``: recordings (MCAP, ros2msg schemas, CDR)."""

from __future__ import annotations

import json
import signal
import sys
import threading
import time

from carma.cli._common import add_connect_argument


def register(sub) -> None:
    parser = sub.add_parser("bag", help="record, inspect, play, export and replay recordings (MCAP)")
    verbs = parser.add_subparsers(dest="bag_verb", metavar="ACTION", required=True)

    rec = verbs.add_parser(
        "record", help="record a running system's topics (over Zenoh) until Ctrl-C",
        description="Records every topic (or those given) of a system started with 'carma launch' or "
                    "'carma sim run --realtime --transport zenoh', stamped with the wall clock. "
                    "A path ending in .mcap is one MCAP file; any other path is a rosbag2 bag directory.")
    rec.add_argument("output", help="FILE.mcap, or a bag directory to create")
    rec.add_argument("topics", nargs="*", help="topic names or globs (default: every topic)")
    rec.add_argument("--exclude", action="append", default=[], metavar="PATTERN", help="topics not to record")
    rec.add_argument("--duration", type=float, help="stop after this many seconds (default: until Ctrl-C)")
    rec.add_argument("--compression", choices=("zstd", "none"), default="zstd")
    add_connect_argument(rec)
    rec.set_defaults(func=record)

    info = verbs.add_parser("info", help="duration, start and end, topics with types, counts and rates")
    info.add_argument("bag", help="an MCAP file or a bag directory")
    info.add_argument("--json", action="store_true", help="print JSON")
    info.set_defaults(func=show_info)

    play = verbs.add_parser(
        "play", help="publish a recording at its pace (or --rate times it) over Zenoh",
        description="Publishes every recorded message with its recorded type, so nodes and tools of a "
                    "system on the same Zenoh hub (or started later against this one) receive it.")
    play.add_argument("bag")
    play.add_argument("--rate", type=float, default=1.0, help="speed factor (default 1.0)")
    play.add_argument("--topics", nargs="*", help="only these topics (exact names)")
    play.add_argument("--exclude", nargs="*", default=[], help="not these topics")
    play.add_argument("--hub", default=None, metavar="ENDPOINT",
                      help="Zenoh hub to join or become (default tcp/127.0.0.1:7447; with --ui: only if given)")
    play.add_argument("--ui", action="store_true",
                      help="serve the observer page (and its rosbridge websocket) over the recording's topics "
                           "while it plays, paced by the recording's clock (--rate); in this process only, "
                           "unless --hub is given; prints the addresses")
    play.add_argument("--ui-port", type=int, default=9090, metavar="PORT",
                      help="with --ui: the port on 127.0.0.1 (default %(default)s, 0 = any free port)")
    play.add_argument("--ui-hold", type=float, default=None, metavar="S",
                      help="with --ui: keep serving S seconds after the recording ends (default: until Ctrl-C)")
    play.set_defaults(func=play_bag)

    exp = verbs.add_parser("export", help="per-vehicle time series CSV at the world step (like SUMO FCD)")
    exp.add_argument("bag")
    exp.add_argument("--csv", required=True, metavar="DIR", help="directory for <vehicle>.csv files")
    exp.set_defaults(func=export_bag)

    rep = verbs.add_parser(
        "replay", help="re-run recorded nodes (or a whole vehicle) on their recorded inputs and compare",
        description="--node: rebuilds each node from the parameters the recording holds; --vehicle: rebuilds "
                    "every node of a CARMA vehicle from the recorded scenario and overrides, as the run did. "
                    "Feeds them their recorded inputs on a replay clock and compares what they publish with "
                    "what was recorded. Exit status 0: identical within tolerances; 4: differences.")
    rep.add_argument("bag")
    who = rep.add_mutually_exclusive_group(required=True)
    who.add_argument("--node", action="append", metavar="FQN",
                     help="node to replay, e.g. /veh1/environment/sensor_fusion (repeatable)")
    who.add_argument("--vehicle", metavar="ID", help="replay every node of this CARMA vehicle, e.g. veh1")
    rep.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                     help="change a parameter: with --node the node's (host.gnss_sigma_m=2.0), with --vehicle "
                          "as 'carma sim run --set' (veh1.guidance.plugin_params.Platooning.time_gap_s=1.0)")
    rep.add_argument("--atol", type=float, default=1e-6, help="absolute tolerance for numbers")
    rep.add_argument("--rtol", type=float, default=1e-9, help="relative tolerance for numbers")
    rep.add_argument("--json", action="store_true", help="print the comparison as JSON")
    rep.set_defaults(func=replay_bag)


def record(args) -> int:
    from carma.bag.recorder import Recorder
    from carma.cli._common import open_transport

    transport = open_transport(args)
    recorder = None
    stop = threading.Event()
    previous = {}

    def handler(signum, frame) -> None:
        stop.set()

    try:
        recorder = Recorder(args.output, topics=args.topics or None, exclude=args.exclude, time_source="wall",
                            compression="" if args.compression == "none" else args.compression,
                            metadata={"source": f"zenoh {args.connect}"})
        recorder.attach_zenoh(transport)
        if threading.current_thread() is threading.main_thread():
            for sig in (signal.SIGINT, signal.SIGTERM):
                previous[sig] = signal.signal(sig, handler)
        print(f"recording to {args.output} from {args.connect} (Ctrl-C to stop)", file=sys.stderr)
        deadline = None if args.duration is None else time.monotonic() + args.duration
        while not stop.is_set():
            if deadline is not None and time.monotonic() >= deadline:
                break
            stop.wait(0.1 if deadline is None else max(0.0, min(0.1, deadline - time.monotonic())))
    finally:
        for sig, old in previous.items():
            signal.signal(sig, old)
        summary = recorder.close() if recorder is not None else None
        transport.close()
    print(f"recorded {summary.messages} messages on {len(summary.topics)} topics in {summary.duration_s:.1f} s "
          f"to {args.output}")
    return 0


def show_info(args) -> int:
    from carma.bag.reader import BagReader, format_info

    info = BagReader(args.bag).info()
    print(json.dumps(info.to_dict(), indent=2) if args.json else format_info(info))
    return 0


def play_bag(args) -> int:
    from carma.bag.player import BagPlayer
    from carma.bag.reader import BagReader
    from carma.core.context import Context
    from carma.core.errors import ConfigError

    ui_on = getattr(args, "ui", False)
    hold_s = getattr(args, "ui_hold", None)
    if hold_s is not None and (not ui_on or hold_s < 0):
        raise ConfigError(f"--ui-hold: needs --ui and a time >= 0 s, got {hold_s:g}")
    reader = BagReader(args.bag)
    if ui_on and args.hub is None:
        ctx = Context.realtime(rosout=False)  # the bridge is the only listener: no Zenoh
    else:
        from carma.core.transport.zenoh import DEFAULT_HUB, ZenohTransport

        ctx = Context.realtime(transport=ZenohTransport(hub=args.hub or DEFAULT_HUB), rosout=False)
    stop = threading.Event()
    previous = {}
    try:
        ui = _bag_ui(args, reader, ctx) if ui_on else None
        if threading.current_thread() is threading.main_thread():
            for sig in (signal.SIGINT, signal.SIGTERM):
                previous[sig] = signal.signal(sig, lambda s, f: stop.set())
        player = ctx.add_node(BagPlayer, "bag_player", "/", None, reader=reader, rate=args.rate,
                              topics=args.topics, exclude=args.exclude)
        # With the UI the executor runs between messages (the bridge lives on it).
        result = player.play_realtime(stop=stop.is_set, spin=ctx.spin_for if ui is not None else None)
        if ui is not None and not stop.is_set():
            print(f"bag play: the recording ended; serving the last state "
                  f"{'until Ctrl-C' if hold_s is None else f'for {hold_s:g} s'}", file=sys.stderr, flush=True)
            deadline = None if hold_s is None else time.monotonic() + hold_s
            while not stop.is_set() and (deadline is None or time.monotonic() < deadline):
                ctx.spin_for(0.2 if deadline is None else max(0.0, min(0.2, deadline - time.monotonic())))
    finally:
        for sig, old in previous.items():
            signal.signal(sig, old)
        ctx.shutdown()
    print(f"published {result.published} messages on {len(result.topics)} topics: "
          f"{result.recorded_s:.1f} s of recording in {result.wall_s:.1f} s"
          f"{' (stopped)' if stop.is_set() else ''}"
          f"{f'; {result.skipped_undecodable} skipped (unknown type or bad bytes)' if result.skipped_undecodable else ''}")
    return 0


def _bag_ui(args, reader, ctx):
    """The UI service over a recording's playback: the observer page first (a recording
    cannot be commanded), the scene of the scenario it was made from when it names one."""
    import os

    from carma.cli._ui import recording_scene
    from carma.ui.service import UiService

    scene, scenario = recording_scene(reader.read_metadata())
    if scene is None:
        print(f"ui: {scenario}", file=sys.stderr)
        scenario = ""
    ui = UiService(port=args.ui_port, token=os.environ.get("CARMA_UI_TOKEN") or None, scene=scene,
                   config={"source": "recording", "recording": str(args.bag), "scenario": scenario,
                           "pacing": f"the recording's clock x {args.rate:g}", "speed": args.rate})
    ui.attach(ctx)
    return ui


def export_bag(args) -> int:
    from carma.bag.export import export_csv

    written = export_csv(args.bag, args.csv)
    for vehicle, (path, rows) in sorted(written.items()):
        print(f"{vehicle:<10} {rows:6d} rows  {path}")
    return 0


def replay_bag(args) -> int:
    if args.vehicle:
        from carma.bag.vehicle_replay import replay_vehicle

        result = replay_vehicle(args.bag, args.vehicle, overrides=args.set, atol=args.atol, rtol=args.rtol)
    else:
        from carma.bag.replay import replay

        result = replay(args.bag, args.node, overrides=args.set, atol=args.atol, rtol=args.rtol)
    if args.json:
        print(json.dumps(result.to_dict(), indent=2))
    else:
        print(result.text())
    return 0 if result.identical else 4
