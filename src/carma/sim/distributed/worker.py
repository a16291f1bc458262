"""A worker's side of a lockstep run: ``carma sim worker --connect tcp/HOST:PORT --name W``.

The worker joins the coordinator (handshake: platform version and message definitions),
builds the stacks of the CARMA vehicles it is given (no world: the coordinator has it),
then runs barrier by barrier: its frame (cross-partition messages, new subscriptions)
goes to the coordinator, whose answer (everybody else's messages for this worker's
subscriptions) it delivers before running on.  At the end it sends its part of the
report (its vehicles' metrics, failures, CPU time, barrier wait) and exits.

A worker started by a coordinator dies with it (``--parent-pid``: the Linux parent-death
signal, and a check that the parent is still the one it was); one started by hand ends
when the coordinator does not answer a barrier within the barrier timeout.
"""

from __future__ import annotations

import ctypes
import json
import os
import signal
import statistics
import sys
import threading
import time
from typing import Any

import zenoh

from carma.core.errors import CarmaError
from carma.core.transport.zenoh import loopback_config, zenoh_reason
from carma.sim.distributed.protocol import (ALIVE_PREFIX, COORDINATOR_TOKEN, KEY_BARRIER, KEY_FINAL, KEY_JOIN, ProtocolError,
                                            announce_nodes, decode_frame, encode_frame, hello)

__all__ = ["run_worker", "WorkerError"]


class WorkerError(CarmaError):
    """The worker could not join or lost the coordinator (one line)."""

    exit_code = 4


def _die_with_parent(parent_pid: int) -> None:
    """SIGTERM this process when its parent dies (Linux), and check it now (the parent may
    have died before the call); elsewhere a thread polls the parent id."""
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(1, int(signal.SIGTERM))  # PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        pass
    if os.getppid() != parent_pid:
        os._exit(4)

    def watch() -> None:
        while True:
            time.sleep(0.5)
            if os.getppid() != parent_pid:
                os._exit(4)

    threading.Thread(target=watch, name="parent-watch", daemon=True).start()


def _open(connect: str, deadline: float) -> Any:
    last = ""
    while True:
        try:
            return zenoh.open(loopback_config([], [connect], "client"))
        except zenoh.ZError as exc:
            last = zenoh_reason(exc)
        if time.monotonic() >= deadline:
            raise WorkerError(f"worker: nothing answers at {connect} ({last})")
        time.sleep(0.2)


def _ask(session: Any, key: str, payload: bytes, timeout_s: float) -> bytes | None:
    """One query; the first answer's bytes, or None when nobody answered in time."""
    for reply in session.get(key, payload=payload, timeout=timeout_s):
        if reply.ok is not None:
            return reply.ok.payload.to_bytes()
        raise WorkerError(f"worker: the coordinator answered {key} with an error: "
                          f"{reply.err.payload.to_string()}")
    return None


def run_worker(connect: str, name: str, *, join_timeout_s: float = 30.0, parent_pid: int | None = None,
               log_file: str | None = None, out: Any = None) -> int:
    """Join the run at ``connect`` as ``name``, run its vehicles, send the report part."""
    out = out if out is not None else sys.stderr
    if parent_pid is not None:
        _die_with_parent(parent_pid)
    # The coordinator ends a worker through the protocol; SIGTERM (its parent died) exits.
    signal.signal(signal.SIGTERM, lambda *_: os._exit(4))
    deadline = time.monotonic() + join_timeout_s
    session = _open(connect, deadline)
    token = None
    try:
        token = session.liveliness().declare_token(f"{ALIVE_PREFIX}/{name}")
        answer = None
        while answer is None:
            answer = _ask(session, KEY_JOIN, json.dumps(hello(name, os.getpid())).encode(), 2.0)
            if answer is None:
                if time.monotonic() >= deadline:
                    raise WorkerError(f"worker {name}: no lockstep run answers at {connect} "
                                      f"within {join_timeout_s:g} s")
                time.sleep(0.2)
        assignment = json.loads(answer.decode("utf-8"))
        if not assignment.get("ok"):
            raise WorkerError(f"worker {name}: refused: {assignment.get('reason')}")

        ending = threading.Event()  # set when the report part goes out: the coordinator may close

        def on_coordinator(sample: Any) -> None:  # on a Zenoh thread
            if sample.kind == zenoh.SampleKind.DELETE and not ending.is_set():
                print(f"error: worker {name}: the coordinator at {connect} is gone", file=out, flush=True)
                os._exit(4)

        watch = session.liveliness().declare_subscriber(COORDINATOR_TOKEN, on_coordinator)
        try:
            return _run(session, name, dict(assignment, endpoint=connect), log_file, out, ending)
        finally:
            watch.undeclare()
    except WorkerError as exc:
        print(f"error: {exc}", file=out)
        return exc.exit_code
    finally:
        if token is not None:
            token.undeclare()
        session.close()


def _run(zsession: Any, name: str, a: dict[str, Any], log_file: str | None, out: Any,
         ending: threading.Event) -> int:
    from carma.session import Session, StackConfigureError
    from carma.sim.distributed.coordinator import scenario_digest

    t_build = time.perf_counter()
    session = Session(a["scenario"], seed=int(a["seed"]), step_s=a.get("step_s"), overrides=a.get("overrides", []),
                      lockstep=True, hosted=a["vehicles"], host_world=False, log_file=log_file)
    if [v.id for v in session.scenario.carma_vehicles] != list(a["carma_vehicles"]):
        raise WorkerError(f"worker {name}: scenario {a['scenario']} has CARMA vehicles "
                          f"{[v.id for v in session.scenario.carma_vehicles]} here, "
                          f"{a['carma_vehicles']} at the coordinator")
    if scenario_digest(session.scenario) != a.get("scenario_digest"):
        raise WorkerError(f"worker {name}: scenario {a['scenario']} differs from the coordinator's "
                          f"(file digest {scenario_digest(session.scenario)} here, {a.get('scenario_digest')} there)")
    session.lockstep_substeps = int(a["substeps"])
    transport = session.lockstep_transport
    timeout = float(a["barrier_timeout_s"]) + 30.0
    stats = {"barrier_wait_s": 0.0, "barrier_wait_max_ms": 0.0, "messages_sent": 0, "messages_received": 0}
    state = {"ended": None, "built": None}

    offsets: list[float] = []
    delays: list[float] = []

    def exchange(header: dict[str, Any], batch: list) -> tuple[dict[str, Any], list]:
        data = encode_frame(header, batch)
        t0 = time.perf_counter()
        w0 = time.time()
        answer = _ask(zsession, KEY_BARRIER, data, timeout)
        w3 = time.time()
        waited = time.perf_counter() - t0
        stats["barrier_wait_s"] += waited
        stats["barrier_wait_max_ms"] = max(stats["barrier_wait_max_ms"], 1000.0 * waited)
        if answer is None:
            if waited < 0.9 * timeout:  # the query ended without an answer: nobody serves it any more
                raise WorkerError(f"worker {name}: the coordinator at {a['endpoint']} is gone "
                                  f"(no answer to barrier {header['b']})")
            raise WorkerError(f"worker {name}: the coordinator did not answer barrier {header['b']} "
                              f"within {timeout:g} s")
        try:
            got = decode_frame(answer)
        except ProtocolError as exc:
            raise WorkerError(f"worker {name}: {exc}") from None
        t1, t2 = got[0].get("t1"), got[0].get("t2")
        if isinstance(t1, float) and isinstance(t2, float):
            # NTP's estimate: the coordinator's clock minus this one, and the round trip
            # without the time the coordinator held the frame (waiting for the others).
            offsets.append(((t1 - w0) + (t2 - w3)) / 2.0)
            delays.append(max(0.0, (w3 - w0) - (t2 - t1)))
        return got

    tokens: list[Any] = []

    def barrier(b: int) -> bool:
        if b == 0:
            state["built"] = time.perf_counter() - t_build
            tokens.extend(announce_nodes(zsession, session.runner.ctx, name))
        ctx = session.runner.ctx
        batch = transport.take_outbox()
        stats["messages_sent"] += len(batch)
        header = {"name": name, "b": b, "t": ctx.now() - session._origin_s,
                  "subs": [list(p) for p in transport.local_subscriptions()]}
        answer, delivered = exchange(header, batch)
        if answer.get("end"):
            state["ended"] = answer.get("reason")
            return False
        transport.add_subscriptions((str(t), int(p)) for t, p in answer.get("subs", ()))
        transport.deliver_batch(delivered)
        stats["messages_received"] += len(delivered)
        return True

    session.barrier = barrier
    try:
        part = session.run(float(a["duration_s"]))
    except StackConfigureError as exc:
        # Tell the coordinator why this worker cannot start; it ends the run with the lines.
        exchange({"name": name, "b": 0, "t": 0.0, "subs": [], "startup_failures": exc.failures}, [])
        part = {"vehicles": {}, "node_failures": [], "callback_errors": []}
    for token in tokens:
        token.undeclare()
    stats["cpu_s"] = round(time.process_time(), 3)
    if offsets:
        stats["clock_offset_ms"] = round(1000.0 * statistics.median(offsets), 3)
        ordered = sorted(delays)
        stats["latency_ms"] = {"p50": round(500.0 * ordered[len(ordered) // 2], 4),  # one way: half the trip
                               "p99": round(500.0 * ordered[min(len(ordered) - 1, int(0.99 * len(ordered)))], 4),
                               "samples": len(ordered)}
    stats["build_s"] = round(state["built"], 3) if state["built"] is not None else None
    stats["barrier_wait_s"] = round(stats["barrier_wait_s"], 6)
    stats["barrier_wait_max_ms"] = round(stats["barrier_wait_max_ms"], 3)
    final = json.dumps({"name": name, "report": part, "stats": stats, "ended": state["ended"]}, default=_json_default)
    ending.set()
    if _ask(zsession, KEY_FINAL, final.encode("utf-8"), 10.0) is None:
        print(f"error: worker {name}: the coordinator did not take the report part", file=out)
        return 4
    return 0


def _json_default(value: Any) -> Any:
    import numpy as np

    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    raise TypeError(f"not JSON: {type(value).__name__}")
