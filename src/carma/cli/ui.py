"""``carma ui``: the rosbridge server (operator and observer UI) for a running system.

It joins a system started with ``carma launch`` (or ``carma sim run NAME --realtime
--transport zenoh``) over Zenoh as a client (loopback, scouting off), and serves the same
bridge ``carma sim run NAME --ui`` serves in-process.  It runs until Ctrl-C / SIGTERM or
``--duration`` seconds, then prints its figures.
"""

from __future__ import annotations

import os
import signal
import sys
import threading


def register(sub) -> None:
    from carma.cli._common import add_connect_argument

    parser = sub.add_parser(
        "ui", help="serve the rosbridge websocket (operator and observer UI) for a running system",
        epilog="exit status: 0 stopped by Ctrl-C / SIGTERM or at the end of --duration; 1 bad option, "
               "port taken or no system at the endpoint (one line).")
    add_connect_argument(parser)
    parser.add_argument("--host", default="127.0.0.1",
                        help="address to listen on (default %(default)s: this machine only)")
    parser.add_argument("--port", type=int, default=9090, help="websocket port (default %(default)s, 0 = any free)")
    parser.add_argument("--token", default=None,
                        help="the operator token (default: $CARMA_UI_TOKEN, else a fresh one, printed at start)")
    parser.add_argument("--duration", type=float, default=0.0, help="stop after S seconds (0 = run until stopped)")
    parser.add_argument("--service-timeout", type=float, default=5.0, metavar="S",
                        help="seconds a service call through the bridge may take (default %(default)s)")
    parser.set_defaults(func=run_ui)


def run_ui(args) -> int:
    from carma.cli._common import open_context
    from carma.core.errors import ConfigError
    from carma.ui.rosapi import SnapshotGraphView
    from carma.ui.service import UiService

    if args.duration < 0:
        raise ConfigError(f"--duration: must be >= 0 s, got {args.duration:g}")
    token = args.token or os.environ.get("CARMA_UI_TOKEN") or None
    ui = UiService(host=args.host, port=args.port, token=token, service_timeout_s=args.service_timeout)
    ctx = open_context(args)
    graph = None
    try:
        graph = SnapshotGraphView(lambda: ctx.transport.graph_snapshot(0.5), refresh_s=1.0)
        ui.graph = graph
        ui.attach(ctx)
        print(f"ui: bridging the system at {args.connect}", flush=True)
        stop = threading.Event()

        def on_signal(signum, frame) -> None:
            stop.set()
            ctx.stop()

        previous = {}
        if threading.current_thread() is threading.main_thread():
            for name in ("SIGINT", "SIGTERM"):
                number = getattr(signal, name)
                previous[number] = signal.signal(number, on_signal)
        try:
            if args.duration > 0:
                ctx.spin_for(args.duration)
            else:
                ctx.spin()
        finally:
            for number, handler in previous.items():
                signal.signal(number, handler)
    finally:
        figures = ui.figures()
        if graph is not None:
            graph.close()
        ctx.shutdown()
    print(f"ui: {figures.get('clients_total', 0)} clients, {figures.get('sent', 0)} frames sent, "
          f"{figures.get('dropped', 0)} dropped, {figures.get('refused', 0)} operations refused, "
          f"{figures.get('bad_frames', 0)} bad frames", file=sys.stderr)
    return 0
