"""Recorder throughput: messages per second into MCAP, for a small message.

Three paths, each writing ``--messages`` messages to a fresh file (chunks of at most 1 s of
recorded time and 0.5 s of wall time, zstd, summary at close; the time includes closing):

- ``raw``: :meth:`Recorder.write_raw` with CDR bytes already made (what ``carma bag
  record`` does with Zenoh samples);
- ``message``: :meth:`Recorder.write` of a ``std_msgs/Float64`` message (serialise + write);
- ``tap``: a node publishing ``std_msgs/Float64`` on a timer in a simulated context with the
  recorder tapping the in-process transport (what ``carma sim run --record`` does), minus
  the same loop without the recorder: the recorder's cost per message in a run.

Messages are stamped 10 us apart (100 kHz of recorded time) so chunks close on the 1 s bound
as in a real recording.  Prints messages/s per path and checks the goal (>= 100,000/s for
``raw`` and ``message``); ``--write`` writes out/bench_recorder.md for docs/BENCHMARKS.md.

    PYTHONPATH=src .venv/bin/python bench/bench_recorder.py [--messages 300000] [--write]
"""

from __future__ import annotations

import argparse
import datetime
import os
import platform
import sys
import tempfile
import time
from pathlib import Path

from carma import msgs
from carma.bag import BagReader, Recorder
from carma.msgs import std_msgs

GOAL_PER_S = 100_000
STEP_NS = 10_000


def bench_raw(path: Path, n: int) -> float:
    data = msgs.serialize(std_msgs.Float64(data=1.25))
    t0 = time.perf_counter()
    rec = Recorder(path)
    write = rec.write_raw
    for i in range(n):
        write("/bench/value", "std_msgs/msg/Float64", data, i * STEP_NS)
    rec.close()
    return time.perf_counter() - t0


def bench_message(path: Path, n: int) -> float:
    msg = std_msgs.Float64(data=1.25)
    t0 = time.perf_counter()
    rec = Recorder(path)
    write = rec.write
    for i in range(n):
        write("/bench/value", msg, i * 1e-5)
    rec.close()
    return time.perf_counter() - t0


def _run_context(n: int, path: Path | None) -> float:
    from carma.core import Context
    from carma.core.node import Node

    ctx = Context.simulated(seed=1, rosout=False)
    rec = None
    if path is not None:
        rec = Recorder(path)
        rec.attach(ctx.transport)
    node = ctx.add_node(Node, "talker", "/bench")
    pub = node.create_publisher(std_msgs.Float64, "value")
    msg = std_msgs.Float64(data=1.25)
    publish = pub.publish
    node.create_timer(1e-5, lambda: publish(msg))
    t0 = time.perf_counter()
    ctx.spin_until(n * 1e-5 + 1e-7)
    if rec is not None:
        rec.close()
    elapsed = time.perf_counter() - t0
    ctx.shutdown()
    return elapsed


def bench_tap(path: Path, n: int) -> tuple[float, float]:
    base = _run_context(n, None)
    with_recorder = _run_context(n, path)
    return with_recorder, base


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--messages", type=int, default=300_000)
    parser.add_argument("--write", action="store_true", help="write out/bench_recorder.md")
    args = parser.parse_args(argv)
    n = args.messages
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for name, fn in (("raw", bench_raw), ("message", bench_message)):
            path = Path(tmp) / f"{name}.mcap"
            elapsed = fn(path, n)
            info = BagReader(path).info()
            assert info.messages == n, (name, info.messages)
            rows.append((name, n / elapsed, elapsed, path.stat().st_size / n, info.chunks))
        path = Path(tmp) / "tap.mcap"
        with_rec, base = bench_tap(path, n // 3)
        info = BagReader(path).info()
        extra = with_rec - base
        rows.append(("tap", (n // 3) / extra if extra > 0 else float("inf"), extra, path.stat().st_size / info.messages,
                     info.chunks))
    ok = all(rate >= GOAL_PER_S for name, rate, *_ in rows if name != "tap")
    lines = [f"messages per path: {n} (tap: {n // 3}, cost over the same run without the recorder)",
             "| path | messages/s | seconds | bytes/message on disk | chunks |", "|---|---|---|---|---|"]
    for name, rate, elapsed, per, chunks in rows:
        lines.append(f"| {name} | {rate:,.0f} | {elapsed:.3f} | {per:.1f} | {chunks} |")
    lines.append(f"goal >= {GOAL_PER_S:,}/s (raw, message): {'met' if ok else 'NOT MET'}")
    text = "\n".join(lines)
    print(text)
    if args.write:
        out = Path("out")
        out.mkdir(exist_ok=True)
        header = (f"Measured {datetime.date.today().isoformat()} on {platform.processor() or platform.machine()}, "
                  f"{os.cpu_count()} cores, Python {sys.version.split()[0]}: "
                  f"`PYTHONPATH=src .venv/bin/python bench/bench_recorder.py --messages {n}`\n\n")
        (out / "bench_recorder.md").write_text(header + text + "\n")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
