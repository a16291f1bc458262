"""Launch files: a set of nodes started in one process or several.

A launch file is YAML::

    transport: inproc          # inproc | zenoh (forced to zenoh when several processes)
    clock: wall                # wall | sim (sim needs duration_s)
    seed: 1
    duration_s: 5              # optional: stop after this long
    log_file: logs/demo.log    # optional
    zenoh: {hub: "tcp/127.0.0.1:7447"}
    nodes:
      - class: carma.core.demo:Talker     # "module:Class" of a Node subclass
        name: talker
        namespace: /demo
        process: a                         # optional process group
        params: {period_s: 0.1}

Every node of the first process group runs in this process; each other group runs in a
child process (``carma launch FILE --process NAME``) and they meet over Zenoh: the first
process listens on the hub endpoint (default ``tcp/127.0.0.1:7447``, the endpoint the
``carma node|topic|service`` tools connect to), so a second launch there is refused.
Without ``duration_s`` a launch runs until Ctrl-C (or SIGTERM), which stops every process.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import threading
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Literal

from carma.core.errors import ConfigError, EndpointInUse
from carma.core.params import load_yaml, validate_params

__all__ = ["LaunchFile", "NodeSpec", "load_launch_file", "run_launch", "import_node_class", "transport_options"]


@dataclass
class NodeSpec:
    name: str
    namespace: str = "/"
    process: str = "main"
    params: dict[str, Any] = field(default_factory=dict)
    class_: str = ""


@dataclass
class ZenohOptions:
    hub: str = "tcp/127.0.0.1:7447"
    prefix: str = ""


@dataclass
class LaunchFile:
    nodes: list[NodeSpec]
    transport: Literal["inproc", "zenoh"] = "inproc"
    clock: Literal["wall", "sim"] = "wall"
    seed: int = 0
    duration_s: float | None = field(default=None, metadata={"min": 0.0})
    log_file: str | None = None
    zenoh: ZenohOptions = field(default_factory=ZenohOptions)
    path: str = ""

    @property
    def processes(self) -> list[str]:
        seen: list[str] = []
        for node in self.nodes:
            if node.process not in seen:
                seen.append(node.process)
        return seen


def import_node_class(spec: str, where: str) -> type:
    from carma.core.node import Node
    from carma.core.targets import TargetError, import_target

    try:
        return import_target(spec, Node)
    except TargetError as exc:
        raise ConfigError(f"{where}: class {exc}") from exc.__cause__


def load_launch_file(path: str | Path) -> LaunchFile:
    data = load_yaml(path, what="launch file")
    raw_nodes = data.get("nodes")
    if not isinstance(raw_nodes, list) or not raw_nodes:
        raise ConfigError(f"{path}: key 'nodes': a non-empty list of nodes is required")
    nodes = []
    for index, raw in enumerate(raw_nodes):
        where = f"{path}: nodes[{index}]"
        if not isinstance(raw, dict):
            raise ConfigError(f"{where}: expected a mapping")
        raw = dict(raw)
        class_ = raw.pop("class", None)
        if not isinstance(class_, str):
            raise ConfigError(f"{where}: key 'class' ('module:Class') is required")
        spec = validate_params(NodeSpec, raw, where)
        spec.class_ = class_
        nodes.append(spec)
    rest = {k: v for k, v in data.items() if k != "nodes"}
    launch = validate_params(LaunchFile, {**rest, "nodes": []}, str(path))
    launch.nodes = nodes
    launch.path = str(path)
    if launch.clock == "sim" and launch.duration_s is None:
        raise ConfigError(f"{path}: key 'duration_s': required when clock is sim")
    if len(launch.processes) > 1:
        launch.transport = "zenoh"
    return launch


def transport_options(launch: LaunchFile, *, hub_role: bool) -> dict[str, Any]:
    """Zenoh options of one process: the first process listens on the hub endpoint (and
    fails with :class:`EndpointInUse` when another system holds it); the others join it
    as clients, so the hub routes between them and the tools (``carma node list`` sees
    every process's nodes through the hub alone)."""
    if launch.transport != "zenoh":
        return {}
    hub = launch.zenoh.hub
    if hub_role:
        return {"listen": [hub], "connect": [], "prefix": launch.zenoh.prefix}
    return {"connect": [hub], "mode": "client", "prefix": launch.zenoh.prefix}


class _StopSignals:
    """SIGINT and SIGTERM stop the context's spin (cleanly, from the main thread only)."""

    def __init__(self, stop: Callable[[], None], *, ignore_after: bool = False) -> None:
        self.stop = stop
        self.ignore_after = ignore_after
        self.received: int | None = None
        self.reason: str | None = None  # why the launch stopped early (a signal's name, ...)
        self._previous: dict[int, Any] = {}

    def request_stop(self, reason: str) -> None:
        """Stop for a reason other than a signal (on the executor thread)."""
        if self.reason is None:
            self.reason = reason
        self.stop()

    def __enter__(self) -> "_StopSignals":
        if threading.current_thread() is threading.main_thread():
            for sig in (signal.SIGINT, signal.SIGTERM):
                self._previous[sig] = signal.signal(sig, self._handle)
        return self

    def _handle(self, signum: int, _frame: Any) -> None:
        self.received = signum
        if self.reason is None:
            self.reason = signal.Signals(signum).name
        self.stop()

    def __exit__(self, *exc: Any) -> None:
        for sig, handler in self._previous.items():
            # A stopped child ignores later signals: it is only exiting (its parent SIGTERMs
            # it although it may already have stopped on the terminal's Ctrl-C).
            signal.signal(sig, signal.SIG_IGN if self.ignore_after and self.reason is not None else handler)


def _watch_parent(ctx: Any, signals: _StopSignals) -> None:
    """A child process stops when its parent goes away (its stdin pipe reaches EOF)."""
    # The raw descriptor, not sys.stdin: a daemon thread blocked in a buffered read holds
    # the reader's lock, and the interpreter aborts at exit when it cannot take that lock
    # to close stdin ("_enter_buffered_busy: could not acquire lock").
    try:
        fd = sys.stdin.fileno()
    except (OSError, ValueError, AttributeError):  # no real stdin: nothing to watch
        return

    def wait_for_eof() -> None:
        try:
            while os.read(fd, 4096):
                pass
        except (OSError, ValueError):
            pass
        ctx.executor.call_soon_threadsafe(signals.request_stop, "parent exited")

    threading.Thread(target=wait_for_eof, name="carma-launch-parent-watch", daemon=True).start()


def run_launch(launch: LaunchFile, process: str | None = None, *, duration_s: float | None = None,
               python: str = sys.executable, child: bool = False, child_grace_s: float = 10.0) -> dict[str, Any]:
    """Run the nodes of one process group here (the first by default) and, when this is the
    first group, start every other group as a child process.  Returns a summary.

    Without a duration the processes run until interrupted: SIGINT (Ctrl-C) or SIGTERM
    stops this process, which then stops its children (SIGTERM) and waits for their
    summaries.  The first process listens on the hub endpoint, so a second launch on the
    same endpoint is refused (:class:`EndpointInUse`); children connect to it.  ``child``
    marks a process started by a parent: it also stops when the parent's pipe closes.
    """
    from carma.core.context import Context

    groups = launch.processes
    own = process or groups[0]
    if own not in groups:
        raise ConfigError(f"{launch.path}: no node is in process {own!r} (processes: {', '.join(groups)})")
    duration = duration_s if duration_s is not None else launch.duration_s
    options = transport_options(launch, hub_role=not child and (process is None or own == groups[0]))
    kwargs: dict[str, Any] = {"seed": launch.seed, "transport": launch.transport, "transport_options": options}
    if launch.log_file:
        kwargs["log_file"] = launch.log_file
    try:
        ctx = Context.simulated(**kwargs) if launch.clock == "sim" else Context.realtime(**kwargs)
    except EndpointInUse as exc:
        raise EndpointInUse(f"{launch.path}: cannot start: {exc}; stop that system or set zenoh.hub "
                            f"to another endpoint") from None
    children: list[subprocess.Popen] = []
    started = []
    summary: dict[str, Any] = {}
    signals = _StopSignals(ctx.stop, ignore_after=child)
    # The handlers stay installed through the shutdown: a second Ctrl-C, or the SIGTERM a
    # parent sends to a child that already stopped on the terminal's Ctrl-C, does not cut
    # the clean shutdown short (a child that hangs is killed after ``child_grace_s``).
    with signals:
        try:
            if child:
                _watch_parent(ctx, signals)
            for index, spec in enumerate(launch.nodes):
                if spec.process != own:
                    continue
                cls = import_node_class(spec.class_, f"{launch.path}: nodes[{index}]")
                node = ctx.add_node(cls, spec.name, spec.namespace, spec.params,
                                    params_source=f"{launch.path}: nodes[{index}].params")
                started.append(node)
            if process is None:  # the hub is up: start the other groups, which connect to it
                for group in groups[1:]:
                    cmd = [python, "-m", "carma", "launch", launch.path, "--process", group, "--child"]
                    if duration is not None:
                        cmd += ["--duration", str(duration)]
                    children.append(subprocess.Popen(cmd, stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                                     text=True))
            _spin(ctx, duration, signals, simulated=launch.clock == "sim")
            summary = {
                "process": own,
                "nodes": {n.fqn: n.state for n in started},
                "sim_time_s": ctx.now() if launch.clock == "sim" else None,
                "failures": ctx.failures,
                "callback_errors": len(ctx.callback_errors),
            }
            if signals.reason is not None:
                summary["stopped_by"] = signals.reason
            for node in started:
                report = getattr(node, "summary", None)
                if callable(report):
                    summary.setdefault("reports", {})[node.fqn] = report()
        finally:
            interrupted = signals.reason is not None or duration is None
            outputs = _stop_children(children, interrupted, child_grace_s)
            ctx.shutdown()
    summary["children"] = {group: child_proc.returncode for group, child_proc in zip(groups[1:], children)}
    for group, out in zip(groups[1:], outputs):
        try:
            summary.setdefault("reports", {}).update(json.loads(out).get("reports", {}))
        except (json.JSONDecodeError, TypeError, AttributeError):
            summary.setdefault("child_output", {})[group] = out
    return summary


def _spin(ctx: Any, duration: float | None, signals: _StopSignals, *, simulated: bool) -> None:
    """Spin for ``duration`` (forever when None) or until a stop signal.  Wall-clock runs spin
    in slices of at most 1 s, so a signal that came before a slice began still stops it."""
    if simulated:
        if signals.reason is None and duration is not None:
            ctx.spin_for(duration)
        return
    end = None if duration is None else ctx.now() + duration
    while signals.reason is None:
        if end is None:
            ctx.spin_for(1.0)
            continue
        remaining = end - ctx.now()
        if remaining <= 0.0:
            break
        ctx.spin_for(min(1.0, remaining))


def _stop_children(children: list[subprocess.Popen], interrupted: bool, grace_s: float) -> list[str]:
    """Collect each child's output: after a stop, SIGTERM them at once; after a duration,
    let them finish theirs.  A child still running after ``grace_s`` is killed."""
    outputs = []
    for child_proc in children:
        if interrupted and child_proc.poll() is None:
            child_proc.terminate()
        try:
            out, _ = child_proc.communicate(timeout=grace_s)
        except subprocess.TimeoutExpired:
            child_proc.kill()
            out, _ = child_proc.communicate()
        outputs.append(out or "")
    return outputs
