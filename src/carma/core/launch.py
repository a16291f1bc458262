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
child process (``carma launch FILE --process NAME``) and they meet over Zenoh.
"""

from __future__ import annotations

import json
import subprocess
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

from carma.core.errors import ConfigError
from carma.core.params import load_yaml, validate_params

__all__ = ["LaunchFile", "NodeSpec", "load_launch_file", "run_launch", "import_node_class"]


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


def run_launch(launch: LaunchFile, process: str | None = None, *, duration_s: float | None = None,
               python: str = sys.executable) -> dict[str, Any]:
    """Run the nodes of one process group here (the first by default) and, when this is the
    first group, start every other group as a child process.  Returns a summary."""
    from carma.core.context import Context

    groups = launch.processes
    own = process or groups[0]
    if own not in groups:
        raise ConfigError(f"{launch.path}: no node is in process {own!r} (processes: {', '.join(groups)})")
    duration = duration_s if duration_s is not None else launch.duration_s
    children: list[subprocess.Popen] = []
    if process is None:
        for group in groups[1:]:
            cmd = [python, "-m", "carma", "launch", launch.path, "--process", group]
            if duration is not None:
                cmd += ["--duration", str(duration + 1.0)]
            children.append(subprocess.Popen(cmd, stdout=subprocess.PIPE, text=True))
    options = {"hub": launch.zenoh.hub, "prefix": launch.zenoh.prefix} if launch.transport == "zenoh" else {}
    kwargs: dict[str, Any] = {"seed": launch.seed, "transport": launch.transport, "transport_options": options}
    if launch.log_file:
        kwargs["log_file"] = launch.log_file
    ctx = Context.simulated(**kwargs) if launch.clock == "sim" else Context.realtime(**kwargs)
    started = []
    try:
        for index, spec in enumerate(launch.nodes):
            if spec.process != own:
                continue
            cls = import_node_class(spec.class_, f"{launch.path}: nodes[{index}]")
            node = ctx.add_node(cls, spec.name, spec.namespace, spec.params,
                                params_source=f"{launch.path}: nodes[{index}].params")
            started.append(node)
        try:
            if duration is None:
                ctx.spin()
            else:
                ctx.spin_for(duration)
        except KeyboardInterrupt:
            pass
        summary = {
            "process": own,
            "nodes": {n.fqn: n.state for n in started},
            "sim_time_s": ctx.now() if launch.clock == "sim" else None,
            "failures": ctx.failures,
            "callback_errors": len(ctx.callback_errors),
        }
        for node in started:
            report = getattr(node, "summary", None)
            if callable(report):
                summary.setdefault("reports", {})[node.fqn] = report()
    finally:
        ctx.shutdown()
        outputs = []
        for child in children:
            try:
                out, _ = child.communicate(timeout=(duration or 0) + 10)
            except subprocess.TimeoutExpired:
                child.terminate()
                out, _ = child.communicate()
            outputs.append(out)
    summary["children"] = {group: child.returncode for group, child in zip(groups[1:], children)}
    for group, out in zip(groups[1:], outputs):
        try:
            summary.setdefault("reports", {}).update(json.loads(out).get("reports", {}))
        except (json.JSONDecodeError, TypeError, AttributeError):
            summary.setdefault("child_output", {})[group] = out
    return summary
