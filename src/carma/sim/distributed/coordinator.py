"""The world's side of a lockstep run: workers joined, barriers held, the report merged.

The coordinator is the process of ``carma sim run NAME --workers N``: it runs the world,
the infrastructure and the scenario-wide metrics (the ``world`` partition) and owns the
simulated clock.  At each barrier (:mod:`carma.sim.distributed.schedule`) it waits until
every worker has sent its frame for that barrier (the messages its partitions published
for other partitions, and their new subscriptions), merges them with its own in the
defined order, delivers its share and answers each worker with the messages for its
subscriptions.  Nobody goes past a barrier before everybody has reached it.

A worker is *lost* when its process exits (local workers), its liveliness token goes
away (any worker: the process or the link died), or it does not reach a barrier within
``barrier_timeout_s``; a worker that never joins within ``join_timeout_s`` or is refused
at the handshake ends the run the same way.  The run then ends at once: the other workers
are told to stop and send their part, the report covers the simulated time reached, is
marked interrupted and names the worker and the reason (``report["distributed"]``).
"""

from __future__ import annotations

import json
import os
import queue
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import zenoh

from carma.core.errors import CarmaError
from carma.core.transport.zenoh import loopback_config, zenoh_reason
from carma.sim.distributed.placement import Placement
from carma.sim.distributed.protocol import (ALIVE_PREFIX, COORDINATOR_TOKEN, KEY_BARRIER, KEY_FINAL, KEY_JOIN, ProtocolError,
                                            announce_nodes, check_hello, decode_frame, encode_frame, message_definitions_hash,
                                            platform_version)
from carma.sim.distributed.schedule import barrier_times
from carma.sim.distributed.transport import batch_order

__all__ = ["Coordinator", "DistributedRunError", "scenario_digest"]


class DistributedRunError(CarmaError):
    """A worker was lost, refused or never joined: the run ended early (exit status 4)."""

    exit_code = 4


def scenario_digest(scenario: Any) -> str:
    """What a worker checks it loaded the same scenario with: the file's bytes when it has
    one, else its name."""
    import hashlib

    path = Path(getattr(scenario, "source", "") or "")
    data = path.read_bytes() if path.is_file() else str(getattr(scenario, "name", "")).encode()
    return hashlib.sha256(data).hexdigest()[:16]


class _Peer:
    def __init__(self, name: str, vehicles: list[str]) -> None:
        self.name = name
        self.vehicles = vehicles
        self.proc: subprocess.Popen | None = None
        self.log_path: Path | None = None
        self.hello: dict[str, Any] | None = None
        self.pending: tuple[Any, dict[str, Any], list] | None = None
        self.topics: set[str] = set()
        self.final: dict[str, Any] | None = None
        self.lost = False
        self.sent = 0
        self.received = 0
        self.received_wall_s = 0.0


class Coordinator:
    """Joins the workers of ``placement`` and holds the barriers of ``session`` (a
    :class:`carma.session.Session` built with ``lockstep=True`` and no hosted vehicles)."""

    def __init__(self, session: Any, placement: Placement, *, scenario_ref: str, duration_s: float,
                 seed: int, step_s: float | None, overrides: list[str], endpoint: str,
                 join_timeout_s: float = 30.0, barrier_timeout_s: float = 60.0,
                 worker_log_dir: str | None = None, realtime: bool = False) -> None:
        self.session = session
        self.placement = placement
        self.scenario_ref = scenario_ref
        self.duration_s = float(duration_s)
        self.seed = seed
        self.step_s = step_s
        self.overrides = list(overrides)
        self.endpoint = endpoint
        self.join_timeout_s = float(join_timeout_s)
        self.barrier_timeout_s = float(barrier_timeout_s)
        self.worker_log_dir = worker_log_dir
        # Real time: barriers are released at their simulated time on the wall clock, so
        # every process follows the world's clock (the nodes keep the simulated clock).
        self.realtime = realtime
        self._wall_origin: float | None = None
        self.late_barriers = 0
        self.worst_lag_s = 0.0
        self.peers = {name: _Peer(name, placement.hosted_by(name)) for name in placement.workers}
        self._partition_owner = {vid: w for vid, w in placement.vehicles.items()}
        self._events: queue.Queue = queue.Queue()
        self._zenoh: Any = None
        self._decls: list[Any] = []
        self._tmp: tempfile.TemporaryDirectory | None = None
        self.error: str | None = None
        self.lost_worker: str | None = None
        self.startup_failures: list[str] = []
        self.ending = False
        self.barrier_number = 0
        self._times = barrier_times(session.runner.step_s, self.duration_s, session.lockstep_substeps)
        self.wait_s = 0.0
        self.wait_max_s = 0.0
        self.exchange_s = 0.0
        self.messages = 0
        self._cpu0 = time.process_time()
        session.barrier = self.barrier
        session.finish_hook = self.finish

    # ------------------------------------------------------------------ start
    def start(self) -> None:
        """Listen, then start the local workers (they connect to ``endpoint``)."""
        try:
            self._zenoh = zenoh.open(loopback_config([self.endpoint], [], "router"))
        except zenoh.ZError as exc:
            raise CarmaError(f"lockstep: cannot listen on {self.endpoint}: {zenoh_reason(exc)}") from None
        put = self._events.put
        wall = time.time
        # Each event carries the wall time it arrived (the receive stamp of the clock
        # offset and latency measurement, taken on the Zenoh thread, before any queueing).
        self._decls.append(self._zenoh.declare_queryable(KEY_JOIN, lambda q: put(("join", q, _payload(q), wall()))))
        self._decls.append(self._zenoh.declare_queryable(
            KEY_BARRIER, lambda q: put(("barrier", q, _payload(q), wall()))))
        self._decls.append(self._zenoh.declare_queryable(KEY_FINAL, lambda q: put(("final", q, _payload(q), wall()))))

        def on_alive(sample: Any) -> None:
            if sample.kind == zenoh.SampleKind.DELETE:
                put(("gone", None, str(sample.key_expr).rsplit("/", 1)[-1], wall()))

        self._decls.append(self._zenoh.liveliness().declare_subscriber(f"{ALIVE_PREFIX}/*", on_alive))
        # Workers watch this token: when the coordinator dies they stop at once.
        self._decls.append(self._zenoh.liveliness().declare_token(COORDINATOR_TOKEN))
        if self.placement.local:
            self._tmp = tempfile.TemporaryDirectory(prefix="carma-workers-")
            log_dir = Path(self.worker_log_dir or self._tmp.name)
            log_dir.mkdir(parents=True, exist_ok=True)
            for name in self.placement.local:
                self._spawn(self.peers[name], log_dir)

    def _spawn(self, peer: _Peer, log_dir: Path) -> None:
        peer.log_path = log_dir / f"{peer.name}.log"
        cmd = [sys.executable, "-m", "carma", "sim", "worker", "--connect", self.endpoint, "--name", peer.name,
               "--join-timeout", f"{self.join_timeout_s:g}", "--parent-pid", str(os.getpid())]
        with open(peer.log_path, "wb") as log:
            # A session of its own: Ctrl-C in the terminal reaches the coordinator only, which
            # ends the workers through the protocol; the worker dies with its parent.
            peer.proc = subprocess.Popen(cmd, stdin=subprocess.DEVNULL, stdout=log, stderr=subprocess.STDOUT,
                                         start_new_session=True, env=dict(os.environ))

    def join(self) -> bool:
        """Wait until every worker has joined (answering hellos); False when one did not."""
        return self._wait(lambda: all(p.hello is not None for p in self.peers.values()),
                          self.join_timeout_s, "join")

    # ------------------------------------------------------------------ events
    def _wait(self, done: Any, timeout_s: float, what: str) -> bool:
        """Handle events until ``done()``; False on a failure (unless ending: then only on
        the timeout), a stop request or the timeout (which names the worker)."""
        deadline = time.monotonic() + timeout_s
        while not done():
            if self.error is not None and not self.ending:
                return False
            if self.session.stop_requested and not self.ending:
                return False
            for peer in self.peers.values():
                if peer.proc is not None and peer.final is None and not peer.lost and peer.proc.poll() is not None:
                    self._lose(peer, _exit_text(peer.proc.returncode) + _last_line(peer.log_path))
            if self.error is not None and not self.ending:
                return False
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                self._timeout(what, timeout_s)
                return False
            try:
                event = self._events.get(timeout=min(0.05, remaining))
            except queue.Empty:
                continue
            self._handle(*event)
        return True

    def _timeout(self, what: str, timeout_s: float) -> None:
        if what == "join":
            missing = [p.name for p in self.peers.values() if p.hello is None]
            self._fail(missing[0], f"worker {missing[0]} did not join within {timeout_s:g} s "
                                   f"(start it with: carma sim worker --connect {self.endpoint} --name {missing[0]})")
        elif what == "final":
            missing = [p.name for p in self.peers.values() if p.hello is not None and p.final is None and not p.lost]
            if missing:
                self._fail(missing[0], f"worker {missing[0]} did not send its part of the report within {timeout_s:g} s")
        else:
            missing = [p.name for p in self.peers.values() if p.pending is None]
            self._fail(missing[0], f"worker {missing[0]} did not reach {what} within {timeout_s:g} s")

    def _fail(self, worker: str | None, reason: str) -> None:
        if self.error is None:
            self.error = reason
            self.lost_worker = worker
            self.session._stop_requested = True

    def _lose(self, peer: _Peer, how: str) -> None:
        peer.lost = True
        where = (f" at barrier {self.barrier_number} ({self._barrier_time(self.barrier_number):.2f} s simulated)"
                 if self.barrier_number else " before the run started")
        self._fail(peer.name, f"worker {peer.name} lost{where}: {how}")

    def _barrier_time(self, b: int) -> float:
        return self._times[b - 1] if 0 < b <= len(self._times) else 0.0

    def _handle(self, kind: str, query: Any, payload: Any, received_wall_s: float) -> None:
        if kind == "gone":
            peer = self.peers.get(payload)
            if peer is not None and peer.final is None and not peer.lost and peer.hello is not None:
                self._lose(peer, "its liveliness token was withdrawn (process or link died)")
            return
        if kind == "join":
            self._on_join(query, payload)
        elif kind == "barrier":
            self._on_barrier(query, payload, received_wall_s)
        elif kind == "final":
            try:
                data = json.loads(payload.decode("utf-8"))
                peer = self.peers[data["name"]]
            except (ValueError, KeyError, UnicodeDecodeError):
                _reply(query, b"{}")
                return
            peer.final = data
            _reply(query, b'{"ok":true}')

    def _on_join(self, query: Any, payload: bytes) -> None:
        if self.ending:
            _reply(query, json.dumps({"ok": False, "reason": f"the run ended ({self.error or 'stopped'})"}).encode())
            return
        try:
            data = json.loads(payload.decode("utf-8"))
            if not isinstance(data, dict):
                raise ValueError("not an object")
        except (ValueError, UnicodeDecodeError) as exc:
            _reply(query, json.dumps({"ok": False, "reason": f"hello does not parse: {exc}"}).encode())
            return
        joined = {p.name for p in self.peers.values() if p.hello is not None}
        reason = check_hello(data, set(self.peers), joined)
        if reason is not None:
            _reply(query, json.dumps({"ok": False, "reason": reason}).encode())
            name = data.get("name")
            # A refused worker of this run (version or definitions) ends the run; a stranger
            # (a name not in the placement) or a duplicate is only turned away.
            if name in self.peers and name not in joined:
                self.peers[name].lost = True
                self._fail(name, reason)
            return
        peer = self.peers[data["name"]]
        peer.hello = data
        scenario = self.session.scenario
        assignment = {
            "ok": True, "scenario": self.scenario_ref, "scenario_digest": scenario_digest(scenario),
            "seed": self.seed, "step_s": self.step_s, "duration_s": self.duration_s,
            "overrides": self.overrides, "substeps": self.session.lockstep_substeps,
            "vehicles": peer.vehicles, "carma_vehicles": [v.id for v in scenario.carma_vehicles],
            "barrier_timeout_s": self.barrier_timeout_s, "version": platform_version(),
            "msgs": message_definitions_hash(),
        }
        _reply(query, json.dumps(assignment).encode())

    def _on_barrier(self, query: Any, payload: bytes, received_wall_s: float) -> None:
        try:
            header, batch = decode_frame(payload)
            peer = self.peers[header["name"]]
        except (ProtocolError, KeyError, TypeError) as exc:
            _reply(query, encode_frame({"end": True, "reason": f"bad barrier frame: {exc}"}, []))
            return
        if self.ending or self.error is not None:
            _reply(query, encode_frame({"end": True, "reason": self.error or "the run ended"}, []))
            if header.get("startup_failures"):
                self.startup_failures.extend(header["startup_failures"])
            return
        if header.get("startup_failures"):
            self.startup_failures.extend(header["startup_failures"])
        peer.pending = (query, header, batch)
        peer.received_wall_s = received_wall_s

    # ------------------------------------------------------------------ barriers
    def barrier(self, b: int) -> bool:
        """The coordinator's side of barrier ``b`` (0: the start): False ends the run."""
        self.barrier_number = b
        if self.error is not None:
            return False
        if b == 0 and not self.join():
            return False
        if b == 0:
            self._decls.extend(announce_nodes(self._zenoh, self.session.runner.ctx, "coordinator"))
        transport = self.session.lockstep_transport
        local = transport.take_outbox()
        subs = list(transport.local_subscriptions())
        t0 = time.perf_counter()
        timeout = self.barrier_timeout_s if b else max(self.barrier_timeout_s, self.join_timeout_s)
        if not self._wait(lambda: all(p.pending is not None for p in self.peers.values()), timeout,
                          f"barrier {b}" if b else "the start (building its vehicles)"):
            return False
        t1 = time.perf_counter()
        waited = t1 - t0
        self.wait_s += waited
        self.wait_max_s = max(self.wait_max_s, waited)
        if self.startup_failures:
            self._fail(None, "; ".join(self.startup_failures))
            return False
        expected = self._barrier_time(b)
        merged = local
        for peer in self.peers.values():
            _query, header, batch = peer.pending
            if header.get("b") != b or (b and abs(float(header.get("t", -1.0)) - expected) > 1e-6):
                self._fail(peer.name, f"worker {peer.name} is out of step: barrier {header.get('b')} at "
                                      f"{header.get('t')} s, expected barrier {b} at {expected} s")
                return False
            merged.extend(batch)
            peer.sent += len(batch)
            subs.extend((str(t), int(p)) for t, p in header.get("subs", ()))
        merged.sort(key=batch_order)
        transport.add_subscriptions(subs)
        partitions = transport.partitions
        for topic, part in subs:
            owner = self._partition_owner.get(partitions[part]) if 0 <= part < len(partitions) else None
            if owner is not None:
                self.peers[owner].topics.add(topic)
        transport.deliver_batch(merged)
        subs_json = [[t, p] for t, p in subs]
        if self.realtime:
            self._pace(b)
        for peer in self.peers.values():
            query = peer.pending[0]
            topics = peer.topics
            share = [m for m in merged if m[2] in topics]
            peer.received += len(share)
            # t1/t2: when the frame arrived and when the answer leaves, on this clock; with
            # the worker's send and receive times they give its clock offset and the latency.
            _reply(query, encode_frame({"b": b, "subs": subs_json, "t1": peer.received_wall_s, "t2": time.time()},
                                       share))
            peer.pending = None
        self.messages += len(merged)
        self.exchange_s += time.perf_counter() - t1
        return True

    def _pace(self, b: int) -> None:
        """Real time: release barrier ``b`` no earlier than its simulated time after the
        start (wall clock); count how late the ones released late were."""
        now = time.monotonic()
        if b == 0 or self._wall_origin is None:
            self._wall_origin = now
            return
        due = self._wall_origin + self._barrier_time(b)
        if due > now:
            time.sleep(due - now)
        else:
            lag = now - due
            self.late_barriers += lag > 0.005
            self.worst_lag_s = max(self.worst_lag_s, lag)

    # ------------------------------------------------------------------ the end
    def finish(self) -> None:
        """After the last barrier (or a failure, or a stop): tell waiting workers to end,
        collect every live worker's part of the report and hand it to the session."""
        self.ending = True
        reason = self.error or ("stopped" if self.session.stop_requested else "the run ended")
        for peer in self.peers.values():
            if peer.pending is not None:
                _reply(peer.pending[0], encode_frame({"end": True, "reason": reason}, []))
                peer.pending = None
        self._wait(lambda: all(p.final is not None or p.lost or p.hello is None for p in self.peers.values()),
                   max(15.0, self.barrier_timeout_s), "final")
        for peer in self.peers.values():
            if peer.final is None:
                continue
            part = peer.final.get("report") or {}
            self.session.remote_vehicle_reports.update(part.get("vehicles") or {})
            self.session.remote_failures.append((part.get("node_failures") or [], part.get("callback_errors") or []))

    def summary(self) -> dict[str, Any]:
        """``report["distributed"]``: placement, per-worker CPU and barrier wait, the error."""
        barriers = max(self.barrier_number, 1)
        steps = max(1, round(self.barrier_number / (self.session.lockstep_substeps + 1)))
        workers = {}
        for peer in self.peers.values():
            final = peer.final or {}
            stats = final.get("stats") or {}
            hello = peer.hello or {}
            workers[peer.name] = {
                "vehicles": peer.vehicles, "host": hello.get("host"), "pid": hello.get("pid"),
                "local": peer.proc is not None, "joined": peer.hello is not None, "lost": peer.lost,
                "cpu_s": stats.get("cpu_s"), "build_s": stats.get("build_s"),
                "barrier_wait_s": stats.get("barrier_wait_s"),
                "barrier_wait_per_step_ms": (round(1000.0 * stats["barrier_wait_s"] / steps, 3)
                                             if stats.get("barrier_wait_s") is not None else None),
                "barrier_wait_max_ms": stats.get("barrier_wait_max_ms"),
                "messages_sent": peer.sent, "messages_received": peer.received,
                "clock_offset_ms": stats.get("clock_offset_ms"), "latency_ms": stats.get("latency_ms"),
            }
        return {
            "workers": workers,
            "placement": dict(self.placement.vehicles),
            "endpoint": self.endpoint,
            "barriers": self.barrier_number, "barriers_per_step": self.session.lockstep_substeps + 1,
            "coordinator": {"cpu_s": round(time.process_time() - self._cpu0, 3),
                            "barrier_wait_s": round(self.wait_s, 6),
                            "barrier_wait_per_step_ms": round(1000.0 * self.wait_s / steps, 3),
                            "barrier_wait_max_ms": round(1000.0 * self.wait_max_s, 3),
                            "exchange_per_barrier_ms": round(1000.0 * self.exchange_s / barriers, 4),
                            "messages": self.messages},
            "error": self.error, "lost_worker": self.lost_worker,
            **({"realtime": {"late_barriers": self.late_barriers, "worst_lag_s": round(self.worst_lag_s, 6)}}
               if self.realtime else {}),
        }

    def close(self) -> None:
        """Reap every local worker (a polite wait, then SIGTERM, then SIGKILL) and close."""
        for peer in self.peers.values():
            proc = peer.proc
            if proc is None:
                continue
            for sig, wait_s in ((None, 5.0 if peer.final is not None else 0.5), (signal.SIGTERM, 3.0),
                                (signal.SIGKILL, 5.0)):
                if proc.poll() is not None:
                    break
                if sig is not None:
                    try:
                        proc.send_signal(sig)
                    except ProcessLookupError:
                        break
                try:
                    proc.wait(timeout=wait_s)
                except subprocess.TimeoutExpired:
                    continue
        for decl in self._decls:
            try:
                decl.undeclare()
            except zenoh.ZError:
                pass
        self._decls.clear()
        if self._zenoh is not None:
            self._zenoh.close()
            self._zenoh = None
        if self._tmp is not None:
            self._tmp.cleanup()
            self._tmp = None


def _payload(query: Any) -> bytes:
    payload = query.payload
    return payload.to_bytes() if payload is not None else b""


def _reply(query: Any, data: bytes) -> None:
    try:
        query.reply(query.key_expr, data)
    except zenoh.ZError:
        pass  # the worker is gone; its loss is detected on its own
    finally:
        query.drop()


def _exit_text(returncode: int) -> str:
    if returncode < 0:
        try:
            return f"its process was killed by {signal.Signals(-returncode).name}"
        except ValueError:
            return f"its process was killed by signal {-returncode}"
    return f"its process exited with status {returncode}"


def _last_line(path: Path | None) -> str:
    """The worker's last log line (its one-line error, when it wrote one)."""
    if path is None or not path.is_file():
        return ""
    try:
        lines = [line for line in path.read_text(errors="replace").splitlines() if line.strip()]
    except OSError:
        return ""
    return f" ({lines[-1].strip()[:300]})" if lines else ""


def run_distributed(scenario: str, *, workers: int = 2, placement_file: str | None = None, seed: int = 1,
                    duration_s: float | None = None, step_s: float | None = None, overrides: list[str] = (),
                    endpoint: str | None = None, join_timeout_s: float = 30.0, barrier_timeout_s: float = 60.0,
                    substeps: int = 1, log_file: str | None = None, progress: Any = None,
                    on_session: Any = None, realtime: bool = False) -> dict[str, Any]:
    """Run ``scenario`` with its CARMA vehicles on workers (``workers`` local processes
    plus any the placement file names); the report gains ``"distributed"``.

    Raises :class:`carma.session.StackConfigureError` when a vehicle's node failed to
    configure (in any process), :class:`DistributedRunError` (with ``.report``, partial)
    when a worker was lost, refused or never joined.  ``on_session(session)`` is called
    once the session exists (the CLI's signal handler stops it)."""
    from carma.session import Session, StackConfigureError
    from carma.sim.distributed.placement import load_placement_file, place
    from carma.sim.distributed.protocol import free_endpoint

    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 0:
        raise CarmaError(f"--workers: expected a count >= 0, got {workers!r}")
    session = Session(scenario, seed=seed, step_s=step_s, overrides=overrides, lockstep=True, hosted=(),
                      log_file=log_file)
    session.lockstep_substeps = substeps
    pins, extra = load_placement_file(placement_file) if placement_file else ({}, [])
    placement = place([v.id for v in session.scenario.carma_vehicles], workers, pins, extra,
                      source=f"--placement {placement_file}")
    duration = session.scenario.duration_s if duration_s is None else float(duration_s)
    coordinator = Coordinator(session, placement, scenario_ref=str(scenario), duration_s=duration, seed=seed,
                              step_s=step_s, overrides=list(overrides), endpoint=endpoint or free_endpoint(),
                              join_timeout_s=join_timeout_s, barrier_timeout_s=barrier_timeout_s,
                              realtime=realtime)
    if on_session is not None:
        on_session(session)
    try:
        coordinator.start()
        try:
            report = session.run(duration, progress)
        except StackConfigureError as exc:
            coordinator.finish()
            exc.report["distributed"] = coordinator.summary()
            raise
        if coordinator.startup_failures:
            report["distributed"] = coordinator.summary()
            raise StackConfigureError(list(coordinator.startup_failures), report)
        report["distributed"] = coordinator.summary()
        if coordinator.error is not None:
            report["interrupted"] = True
            error = DistributedRunError(coordinator.error)
            error.report = report
            raise error
        return report
    finally:
        coordinator.close()
