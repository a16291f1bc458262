"""``carma topic list|echo|hz`` against a running system (over Zenoh)."""

from __future__ import annotations

import json
import sys
import threading
import time

from carma.cli._common import add_connect_argument, open_transport
from carma.core.errors import CarmaError


def register(sub) -> None:
    parser = sub.add_parser("topic", help="list, echo or measure topics of a running system")
    verbs = parser.add_subparsers(dest="topic_verb", metavar="ACTION", required=True)
    lst = verbs.add_parser("list", help="list topics with their types")
    lst.add_argument("-v", "--verbose", action="store_true", help="show publishers and subscribers")
    add_connect_argument(lst)
    lst.set_defaults(func=run_list)
    echo = verbs.add_parser("echo", help="print messages of a topic as JSON lines")
    echo.add_argument("topic")
    echo.add_argument("-n", "--count", type=int, default=0, help="stop after N messages (0 = never)")
    echo.add_argument("--timeout", type=float, default=0.0,
                      help="stop after S seconds (0 = never); exits 1 if fewer messages than asked came")
    add_connect_argument(echo)
    echo.set_defaults(func=run_echo)
    hz = verbs.add_parser("hz", help="measure the publishing rate of a topic")
    hz.add_argument("topic")
    hz.add_argument("--window", type=float, default=2.0, help="seconds per report")
    hz.add_argument("--reports", type=int, default=0, help="stop after N reports (0 = never)")
    add_connect_argument(hz)
    hz.set_defaults(func=run_hz)


def run_list(args) -> int:
    transport = open_transport(args)
    try:
        entries = transport.graph_snapshot(1.0)
    finally:
        transport.close()
    topics: dict[str, dict] = {}
    for kind, node, name, type_ in entries:
        if kind in ("publisher", "subscription"):
            entry = topics.setdefault(name, {"type": type_, "publisher": [], "subscription": []})
            entry[kind].append(node)
    for name in sorted(topics):
        entry = topics[name]
        print(f"{name} [{entry['type']}]")
        if args.verbose:
            print(f"  publishers:  {', '.join(sorted(entry['publisher'])) or '-'}")
            print(f"  subscribers: {', '.join(sorted(entry['subscription'])) or '-'}")
    return 0


def _decode(payload: bytes, encoding: str):
    from carma import msgs
    _, _, typename = encoding.partition(";")
    if not typename:
        return {"_raw_hex": payload.hex()}
    return msgs.to_dict(msgs.deserialize(payload, typename))


def run_echo(args) -> int:
    transport = open_transport(args)
    done = threading.Event()
    count = [0]
    lock = threading.Lock()

    def on_sample(key: str, payload: bytes, encoding: str) -> None:
        try:
            text = json.dumps(_decode(payload, encoding))
        except CarmaError as exc:
            text = json.dumps({"_error": str(exc)})
        with lock:
            if done.is_set():
                return
            print(text, flush=True)
            count[0] += 1
            if args.count and count[0] >= args.count:
                done.set()

    finished = False
    publishers: list[str] | None = None
    try:
        transport.subscribe_raw(transport.key(args.topic), on_sample)
        if not args.timeout:
            publishers = _publishers(transport, args.topic)
            if not publishers and not done.is_set():
                print(f"waiting for {args.topic}: nobody publishes it yet (Ctrl-C to stop; --timeout S gives up "
                      f"after S seconds)", file=sys.stderr, flush=True)
        finished = done.wait(args.timeout or None)
        if not finished:
            publishers = _publishers(transport, args.topic)
    except KeyboardInterrupt:
        return 0
    finally:
        with lock:
            done.set()
        transport.close()
    if finished:
        return 0
    got = count[0]
    who = "nobody publishes it" if not publishers else f"publishers: {', '.join(publishers)}"
    if got == 0:
        print(f"error: no message on {args.topic} within {args.timeout:g} s ({who})", file=sys.stderr)
        return 1
    if args.count:
        print(f"error: {got} of {args.count} messages on {args.topic} within {args.timeout:g} s ({who})",
              file=sys.stderr)
        return 1
    return 0


def _publishers(transport, topic: str) -> list[str]:
    """Nodes the graph says publish ``topic`` (empty when none, or the graph cannot be read)."""
    try:
        entries = transport.graph_snapshot(0.5)
    except Exception:  # noqa: BLE001 - advisory only: the echo itself is what matters
        return []
    return sorted({node for kind, node, name, _t in entries if kind == "publisher" and name == topic})


def run_hz(args) -> int:
    transport = open_transport(args)
    stamps: list[float] = []
    lock = threading.Lock()

    def on_sample(key: str, payload: bytes, encoding: str) -> None:
        with lock:
            stamps.append(time.monotonic())

    reports = 0
    try:
        transport.subscribe_raw(transport.key(args.topic), on_sample)
        while not args.reports or reports < args.reports:
            time.sleep(args.window)
            with lock:
                window, stamps[:] = list(stamps), []
            reports += 1
            if len(window) < 2:
                print(f"{args.topic}: no messages in {args.window:g} s" if not window
                      else f"{args.topic}: 1 message in {args.window:g} s")
                continue
            gaps = [b - a for a, b in zip(window, window[1:])]
            mean = sum(gaps) / len(gaps)
            print(f"{args.topic}: average rate {1.0 / mean:.2f} Hz  min {min(gaps) * 1e3:.1f} ms  "
                  f"max {max(gaps) * 1e3:.1f} ms  ({len(window)} messages)", flush=True)
    except KeyboardInterrupt:
        pass
    finally:
        transport.close()
    return 0
