"""Replay regression: re-run recorded nodes on their recorded inputs and compare outputs.

In the spirit of openpilot's process replay.  A recording made by ``carma sim run
--record`` holds, for every node, its class, parameters, subscriptions and publishers
(``node:<fqn>`` metadata, :meth:`carma.bag.recorder.Recorder.record_nodes`).  For the
chosen nodes :func:`replay`

1. builds a fresh context on a :class:`~carma.core.clock.ReplayClock` that starts where the
   recorded run's clock started, and in it each node from its recorded class and
   parameters (``overrides`` change parameters: ``host.gnss_sigma_m=2.0``);
2. publishes every recorded message on the nodes' input topics (their subscriptions, minus
   what the replayed nodes publish themselves) at its recorded log time plus a picosecond
   (a few float ulps): on the deterministic executor every message of an instant is
   delivered after that instant's timers, and the offset keeps that order although log
   times are stored as whole nanoseconds;
3. captures what the nodes publish (``/rosout`` aside) and compares it, message by message
   per topic, with what they published in the recording: numbers within ``atol + rtol *
   |recorded|``, times within ``time_tol_s``, everything else exactly.

The nodes must be constructible from their parameters alone (sensor fusion, roadway,
route ...); a node that needs constructor arguments or services of other nodes is refused
with the reason.
"""

from __future__ import annotations

import importlib
import math
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from carma import msgs
from carma.bag.errors import BagError
from carma.bag.reader import BagReader

__all__ = ["Difference", "ReplayResult", "TopicComparison", "compare_values", "replay", "replay_built"]

ROSOUT = "/rosout"
MAX_DIFFERENCES = 20
IGNORED_FIELDS = ("planning_time_s",)
"""Fields that measure wall time (``TrajectoryPlan.planning_time_s``): never equal twice."""


@dataclass
class Difference:
    topic: str
    index: int
    time_s: float
    field: str
    recorded: Any
    replayed: Any

    def text(self) -> str:
        return (f"{self.topic} #{self.index} at {self.time_s:.3f} s: {self.field or '(message)'}: "
                f"recorded {self.recorded!r}, replayed {self.replayed!r}")


@dataclass
class TopicComparison:
    topic: str
    recorded: int
    replayed: int
    differing: int = 0


@dataclass
class ReplayResult:
    nodes: list[str]
    overrides: list[str]
    topics: list[TopicComparison] = field(default_factory=list)
    differences: list[Difference] = field(default_factory=list)
    inputs: int = 0
    skipped: list[str] = field(default_factory=list)  # shared topics that could not be compared

    @property
    def identical(self) -> bool:
        return all(t.differing == 0 and t.recorded == t.replayed for t in self.topics)

    def to_dict(self) -> dict[str, Any]:
        return {"nodes": self.nodes, "overrides": self.overrides, "identical": self.identical,
                "inputs": self.inputs, "skipped": self.skipped,
                "topics": [{"topic": t.topic, "recorded": t.recorded, "replayed": t.replayed,
                            "differing": t.differing} for t in self.topics],
                "differences": [{"topic": d.topic, "index": d.index, "time_s": d.time_s, "field": d.field,
                                 "recorded": repr(d.recorded), "replayed": repr(d.replayed)}
                                for d in self.differences]}

    def text(self) -> str:
        lines = [f"replayed {', '.join(self.nodes)} on {self.inputs} recorded inputs"
                 + (f" with {', '.join(self.overrides)}" if self.overrides else "")]
        for t in self.topics:
            verdict = "identical" if t.differing == 0 and t.recorded == t.replayed else (
                f"{t.differing} differ" + ("" if t.recorded == t.replayed else ", counts differ"))
            lines.append(f"  {t.topic:<50} recorded {t.recorded:6d}  replayed {t.replayed:6d}  {verdict}")
        if self.skipped:
            lines.append(f"  not compared (other nodes publish there too): {', '.join(self.skipped)}")
        for d in self.differences[:10]:
            lines.append(f"  first differences: {d.text()}" if d is self.differences[0] else f"                     {d.text()}")
        lines.append("IDENTICAL within tolerances" if self.identical else "DIFFERENT")
        return "\n".join(lines)


# ---------------------------------------------------------------------- comparison

def _is_time(value: Any) -> bool:
    return isinstance(value, dict) and set(value) == {"sec", "nanosec"}


def compare_values(recorded: Any, replayed: Any, path: str, *, atol: float, rtol: float,
                   time_tol_s: float, out: list[tuple[str, Any, Any]], limit: int = 5) -> None:
    """Append (field path, recorded, replayed) for every difference in two JSON forms."""
    if len(out) >= limit:
        return
    if _is_time(recorded) and _is_time(replayed):
        a = recorded["sec"] + recorded["nanosec"] * 1e-9
        b = replayed["sec"] + replayed["nanosec"] * 1e-9
        if abs(a - b) > time_tol_s:
            out.append((path, a, b))
        return
    if isinstance(recorded, dict) and isinstance(replayed, dict):
        for key in recorded.keys() | replayed.keys():
            compare_values(recorded.get(key), replayed.get(key), f"{path}.{key}" if path else key,
                           atol=atol, rtol=rtol, time_tol_s=time_tol_s, out=out, limit=limit)
        return
    if isinstance(recorded, list) and isinstance(replayed, list):
        if len(recorded) != len(replayed):
            out.append((f"{path} (length)", len(recorded), len(replayed)))
            return
        for i, (a, b) in enumerate(zip(recorded, replayed)):
            compare_values(a, b, f"{path}[{i}]", atol=atol, rtol=rtol, time_tol_s=time_tol_s, out=out, limit=limit)
        return
    if (isinstance(recorded, float) or isinstance(replayed, float)) and not isinstance(recorded, bool) \
            and isinstance(recorded, (int, float)) and isinstance(replayed, (int, float)):
        if not math.isclose(recorded, replayed, rel_tol=rtol, abs_tol=atol):
            out.append((path, recorded, replayed))
        return
    if recorded != replayed:
        out.append((path, recorded, replayed))


# ---------------------------------------------------------------------- the replay

def _set_override(params: dict[str, Any], text: str) -> None:
    key, sep, raw = text.partition("=")
    if not sep or not key.strip():
        raise BagError(f"--set {text}: expected KEY=VALUE (a dotted parameter key)")
    try:
        value = yaml.safe_load(raw)
    except yaml.YAMLError as exc:
        raise BagError(f"--set {text}: value is not YAML ({exc})") from None
    target = params
    parts = key.strip().split(".")
    for part in parts[:-1]:
        nxt = target.get(part)
        if not isinstance(nxt, dict):
            raise BagError(f"--set {text}: {part!r} is not a parameter section")
        target = nxt
    target[parts[-1]] = value


def _node_class(fqn: str, path: str) -> type:
    module, _, name = path.rpartition(".")
    try:
        return getattr(importlib.import_module(module), name)
    except (ImportError, AttributeError) as exc:
        raise BagError(f"replay {fqn}: cannot import its class {path} ({exc})") from None


def _time_eps(t_s: float) -> float:
    """How far after its log time a recorded input is replayed: more than the float
    rounding between the original clock value and the whole nanoseconds stored (a few
    ulps), so it comes after the timers of its instant; small enough (1 ps on a simulated
    clock) that the nodes' ``now()`` is the original to 1e-12 s."""
    return max(1e-12, 8.0 * math.ulp(t_s))


def replay(bag: str | Path | BagReader, nodes: Iterable[str], *, overrides: Iterable[str] = (),
           atol: float = 1e-6, rtol: float = 1e-9, time_tol_s: float = 1e-6,
           max_differences: int = MAX_DIFFERENCES) -> ReplayResult:
    """Replay ``nodes`` (fully qualified names) of a recording; see the module doc."""
    reader = bag if isinstance(bag, BagReader) else BagReader(bag)
    records = reader.node_records()
    nodes = list(nodes)
    overrides = list(overrides)
    if not records:
        raise BagError(f"{reader.path}: the recording holds no node records (record with 'carma sim run --record')")
    for fqn in nodes:
        if fqn not in records:
            near = [n for n in records if n.split("/")[-1] == fqn.split("/")[-1]][:5]
            raise BagError(f"{reader.path}: no node {fqn} in the recording"
                           + (f" (did you mean {', '.join(near)}?)" if near else ""))

    def build(ctx: Any) -> list[Any]:
        built = []
        for fqn in nodes:
            rec = records[fqn]
            params = rec["params"]
            for text in overrides:
                _set_override(params, text)
            cls = _node_class(fqn, rec["class"])
            try:
                built.append(ctx.add_node(cls, rec["name"], rec["namespace"], params,
                                          params_source="the recording's parameters"))
            except TypeError as exc:
                raise BagError(f"replay {fqn}: {rec['class']} cannot be rebuilt from its parameters alone "
                               f"({exc})") from None
        return built

    return replay_built(reader, build, label=nodes, overrides=overrides, atol=atol, rtol=rtol,
                        time_tol_s=time_tol_s, max_differences=max_differences, rosout=False)


def replay_built(reader: BagReader, build: Callable[[Any], list[Any]], *, label: list[str],
                 overrides: list[str], atol: float = 1e-6, rtol: float = 1e-9, time_tol_s: float = 1e-6,
                 max_differences: int = MAX_DIFFERENCES, ignore_fields: Iterable[str] = IGNORED_FIELDS,
                 rosout: bool = False) -> ReplayResult:
    """The replay proper: ``build(ctx)`` adds the nodes to replay to a fresh replay context
    and returns them; their subscriptions (minus their own publications) are fed from the
    recording and their publications compared with it.

    Nodes may create publishers and subscriptions after start-up (a plug-in activated by the
    operator): when the first pass finds any, a second pass runs with the full sets, so late
    inputs are fed and late outputs compared (the run is deterministic, the second pass
    creates them at the same moments)."""
    topics_in, topics_out, _n, _l, _c, seen_pub, seen_sub = _pass(reader, build, None, None, rosout)
    if not (seen_pub <= topics_out | {ROSOUT} and seen_sub - seen_pub <= topics_in):
        topics_in, topics_out, _n, _l, _c, seen_pub, seen_sub = _pass(reader, build, seen_sub - seen_pub,
                                                                     seen_pub - {ROSOUT}, rosout)
    _in, outputs, n_inputs, last, captured, _p, _s = topics_in, topics_out, _n, _l, _c, seen_pub, seen_sub
    start = reader.clock_start_s()
    ignored = set(ignore_fields)
    recorded: dict[str, list[tuple[float, bytes, str]]] = {t: [] for t in outputs}
    for m in reader.messages(outputs):
        recorded[m.topic].append((m.log_time_s, m.data, m.typename))
    # Topics that nodes not replayed published too (every radio's /sim/radio/tx): only the
    # messages the replayed nodes sent are compared, told apart by ``sender_id``.
    replayed_fqns = set(captured.pop("\0nodes"))
    shared = {t for fqn, rec in reader.node_records().items() if fqn not in replayed_fqns
              for t in rec["publishers"]} & outputs

    result = ReplayResult(list(label), overrides, inputs=n_inputs)
    for topic in sorted(outputs):
        rec_list, rep_list = recorded[topic], captured.get(topic, [])
        if topic in shared:
            senders = {getattr(msg, "sender_id", None) for _t, msg in rep_list}
            if None in senders or not rep_list:
                result.skipped.append(topic)  # no way to tell whose messages they were
                continue
            rec_list = [r for r in rec_list if getattr(msgs.deserialize(r[1], r[2]), "sender_id", None) in senders]
        comparison = TopicComparison(topic, len(rec_list), len(rep_list))
        for i, ((t_rec, data, typename), (t_rep, msg)) in enumerate(zip(rec_list, rep_list)):
            found: list[tuple[str, Any, Any]] = []
            if abs(t_rec - t_rep) > time_tol_s + _time_eps(t_rec):
                found.append(("(publish time)", t_rec, t_rep))
            a, b = msgs.to_dict(msgs.deserialize(data, typename)), msgs.to_dict(msg)
            if ignored:
                a, b = _without(a, ignored), _without(b, ignored)
            compare_values(a, b, "", atol=atol, rtol=rtol, time_tol_s=time_tol_s, out=found)
            if found:
                comparison.differing += 1
                for path, va, vb in found:
                    if len(result.differences) < max_differences:
                        result.differences.append(Difference(topic, i, t_rec - start, path, va, vb))
        if comparison.recorded != comparison.replayed and len(result.differences) < max_differences:
            result.differences.append(Difference(topic, min(comparison.recorded, comparison.replayed),
                                                 (last - start), "(message count)", comparison.recorded,
                                                 comparison.replayed))
        result.topics.append(comparison)
    return result


def _pass(reader: BagReader, build: Callable[[Any], list[Any]], inputs: set[str] | None,
          outputs: set[str] | None, rosout: bool):
    """One replay run.  ``inputs`` / ``outputs`` None: the nodes' entities after ``build``.
    Returns (inputs, outputs, inputs fed, last log time, captured publications by topic
    (plus the replayed nodes' names under a private key), every topic the nodes published,
    every topic they subscribed)."""
    from carma.core.clock import ReplayClock
    from carma.core.context import Context
    from carma.core.executor import SimExecutor
    from carma.core.node import Node

    seed = int(reader.read_metadata().get("carma", {}).get("seed", 0) or 0)
    start = reader.clock_start_s()
    ctx = Context(executor=SimExecutor(ReplayClock(start)), seed=seed, rosout=rosout)
    try:
        captured: dict[str, list[tuple[float, Any]]] = {}
        clock = ctx.clock
        feeding = [False]

        def tap(topic: str, msg: Any) -> None:  # on before the nodes exist: start-up counts
            if not feeding[0]:
                captured.setdefault(topic, []).append((clock.now(), msg))

        ctx.transport.add_tap(tap)
        built = build(ctx)
        if ctx.failures:
            fqn, what, error = ctx.failures[0]
            raise BagError(f"replay {fqn}: failed to {what}: {error}")

        def entities() -> tuple[set[str], set[str]]:
            pubs = {p.topic for node in built for p in getattr(node, "_publishers", [])}
            subs = {s.topic for node in built for s in getattr(node, "_subscriptions", [])}
            return pubs, subs

        pubs, subs = entities()
        if outputs is None:
            outputs = pubs - {ROSOUT}
        if inputs is None:
            inputs = subs - pubs
        feeder = ctx.add_node(Node, "bag_replay_feed", "/")
        publishers: dict[tuple[str, str], Any] = {}

        def feed(pub: Any, msg: Any) -> None:
            feeding[0] = True
            try:
                pub.publish(msg)
            finally:
                feeding[0] = False

        n_inputs = 0
        last = start
        wanted = inputs - outputs
        for m in reader.messages(where=lambda t: t in wanted or t in outputs):
            t = m.log_time_s
            last = max(last, t)
            if m.topic in outputs:
                continue
            key = (m.topic, m.typename)
            pub = publishers.get(key)
            if pub is None:
                pub = publishers[key] = feeder.create_publisher(msgs.get_type(m.typename), m.topic)
            ctx.executor.call_at(max(t + _time_eps(t), clock.now()), feed, pub, msgs.deserialize(m.data, m.typename))
            n_inputs += 1
        ctx.spin_until(last + _time_eps(last))
        late_pubs, late_subs = entities()
        ctx.shutdown()  # what the nodes publish as they shut down was recorded too
        seen_pub = (late_pubs | pubs | set(captured)) - {ROSOUT}
        captured["\0nodes"] = [node.fqn for node in built]  # type: ignore[list-item]
        return inputs, outputs, n_inputs, last, captured, seen_pub, late_subs | subs
    finally:
        ctx.shutdown()


def _without(value: Any, ignored: set[str]) -> Any:
    """A JSON form without the fields named in ``ignored`` (at any depth)."""
    if isinstance(value, dict):
        return {k: _without(v, ignored) for k, v in value.items() if k not in ignored}
    if isinstance(value, list):
        return [_without(v, ignored) for v in value]
    return value
