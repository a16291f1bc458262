"""Run a scenario: the world node, the CARMA vehicle stacks, metric collectors; a report.

Usage::

    from carma.sim.runner import ScenarioRunner, load_scenario
    report = ScenarioRunner(load_scenario("freeway_idm"), seed=1).run()

Infrastructure nodes that list ``apps`` are started right after the world node, each in
``/<infra id>/`` with its radios and applications (:mod:`carma.infrastructure.app`).

``vehicle_factory(ctx, vehicle_spec)`` (optional) adds the CARMA vehicle stack nodes of one
CARMA vehicle (``vehicle_spec`` is a :class:`carma.sim.scenario.VehicleSpec`: ``id``,
``route``, ``lane``, ``downtrack_m``, ``speed_mps``, free-form ``config``).  Without it
only the world runs and CARMA vehicles are driven by their simulated humans.

Metric collectors are objects with ``attach(ctx)`` (subscribe to what they need) and
``finish() -> dict``; each result lands in ``report["metrics"][name]`` where ``name`` is
the collector's ``name`` attribute or its class name.

Same scenario and seed give the same report except ``wall_time_s``.

A real-time run (``realtime=True``) lets the world catch up with the clock once more
after spinning (so the report covers the whole run) and adds ``report["realtime"]``:
the world node's :meth:`~carma.sim.world_node.WorldNode.timing_report` (integrated
simulated time against the clock, late ticks, catch-up steps, worst lag, time dropped)
and the executor's stalls (callbacks that held it longer than its threshold).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Callable, Iterable, Protocol

from carma.core import Context
from carma.sim.errors import SimError
from carma.sim.scenario import Scenario, VehicleSpec, build_world, load_scenario
from carma.sim.world_node import WorldNode

__all__ = ["ScenarioRunner", "MetricCollector", "load_scenario"]


class MetricCollector(Protocol):
    def attach(self, ctx: Context) -> None: ...

    def finish(self) -> dict: ...


VehicleFactory = Callable[[Context, VehicleSpec], Any]


class ScenarioRunner:
    """Builds the context (simulated clock, seeded), the world node and the vehicles."""

    def __init__(self, scenario: Scenario | str | Path, seed: int,
                 vehicle_factory: VehicleFactory | None = None, step_s: float | None = None,
                 metrics: Iterable[MetricCollector] = (), wall_clock: Any = None,
                 context_options: dict[str, Any] | None = None, realtime: bool = False,
                 host_world: bool = True) -> None:
        if not isinstance(scenario, Scenario):
            scenario = load_scenario(scenario)
        if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
            raise SimError(f"runner: seed must be a non-negative integer, got {seed!r}")
        if step_s is not None and not 0.0 < step_s <= 1.0:
            raise SimError(f"runner: step_s must be in (0, 1] s, got {step_s}")
        self.scenario = scenario
        self.seed = seed
        self.vehicle_factory = vehicle_factory
        self.step_s = step_s or scenario.step_s
        self.metrics = list(metrics)
        self._wall_clock = wall_clock
        self._context_options = dict(context_options or {})
        self.realtime = realtime  # wall clock instead of the deterministic simulated clock
        # False in a lockstep worker (carma.sim.distributed): only the CARMA vehicles the
        # factory builds run here; the world and the infrastructure run in the coordinator.
        self.host_world = host_world
        self.ctx: Context | None = None
        self.world_node: WorldNode | None = None
        #: Radio driver nodes of every launched infrastructure node, by id.
        self.infrastructure: dict[str, dict[str, Any]] = {}

    def build(self) -> Context:
        """Create the context and every node (idempotent); returns the context."""
        if self.ctx is not None:
            return self.ctx
        factory = Context.realtime if self.realtime else Context.simulated
        ctx = factory(seed=self.seed, **self._context_options)
        try:
            if self.host_world:
                world = build_world(self.scenario, self.seed, self.step_s)
                self.world_node = ctx.add_node(
                    WorldNode, "world", namespace="/sim", world=world,
                    params={"step_s": self.step_s,
                            "world_state_rate_hz": self.scenario.world.world_state_rate_hz,
                            "signal_rate_hz": self.scenario.world.signal_rate_hz})
                self.launch_infrastructure(ctx)
            if self.vehicle_factory is not None:
                for spec in self.scenario.carma_vehicles:
                    self.vehicle_factory(ctx, spec)
            for collector in self.metrics:
                collector.attach(ctx)
        except BaseException:
            ctx.shutdown()  # a half-built context still holds its transport (a Zenoh session)
            raise
        self.ctx = ctx
        return ctx

    def launch_infrastructure(self, ctx: Context) -> None:
        """Start every infrastructure node that runs applications, after the world node:
        its radios bound to its radio id, then its apps, in ``/<infra id>/``
        (:func:`carma.infrastructure.app.launch_infrastructure`).  A node without apps
        stays a bare radio position of the channel model."""
        nodes = [node for node in self.scenario.infrastructure if node.apps]
        if not nodes:
            return
        from carma.infrastructure.app import launch_infrastructure

        for node in nodes:
            self.infrastructure[node.id] = launch_infrastructure(ctx, node, source=self.scenario.source)

    def run(self, duration_s: float | None = None) -> dict:
        """Run for ``duration_s`` (default: the scenario's) and return the report."""
        duration = self.scenario.duration_s if duration_s is None else duration_s
        if not duration > 0.0:
            raise SimError(f"runner: duration_s must be positive, got {duration}")
        clock = self._wall_clock
        if clock is None:
            from carma.core import WallClock
            clock = WallClock()
        ctx = self.build()
        t0 = clock.now()
        ctx.spin_for(duration)
        if self.realtime:
            self.world_node.catch_up()
        wall = clock.now() - t0
        return self.report(wall)

    def report(self, wall_time_s: float) -> dict:
        world = self.world_node.world
        vehicles = {}
        for name, (distance, time_in) in sorted(world.distances().items()):
            vehicles[name] = {
                "distance_m": round(distance, 6),
                "mean_speed_mps": round(distance / time_in, 6) if time_in > 0 else 0.0,
            }
        events: dict[str, int] = {}
        for ev in world.event_log:
            events[ev.kind] = events.get(ev.kind, 0) + 1
        stats = world.radio.stats
        sim_time = round(world.time_s - world.start_time_s, 9)
        out = {
            "scenario": self.scenario.name,
            "seed": self.seed,
            "step_s": self.step_s,
            "sim_time_s": sim_time,
            "wall_time_s": wall_time_s,
            "real_time_factor": sim_time / wall_time_s if wall_time_s > 0 else float("inf"),
            "collisions": world.collision_count,
            "vehicles": vehicles,
            "traffic": {"spawned": world.traffic_spawned, "left": world.traffic_left,
                        "present": sum(1 for n in world.vehicle_ids if n.startswith("traffic_")),
                        "mean_speed_mps": round(world.traffic_mean_speed_mps(), 6)},
            "events": events,
            "radio": {"dsrc_sent": stats.sent[0], "dsrc_received": stats.delivered[0],
                      "dsrc_lost": stats.lost[0], "cellular_sent": stats.sent[1],
                      "cellular_received": stats.delivered[1], "cellular_lost": stats.lost[1],
                      "undeliverable": stats.undeliverable},
            "callback_errors": list(self.ctx.callback_errors) if self.ctx else [],
            "metrics": {},
        }
        if self.realtime:
            out["realtime"] = self.realtime_report()
        for collector in self.metrics:
            name = getattr(collector, "name", None) or type(collector).__name__
            out["metrics"][name] = collector.finish()
        return out

    def realtime_report(self) -> dict:
        """World timing plus executor stalls (real-time runs; wall-clock figures)."""
        out = dict(self.world_node.timing_report())
        executor = self.ctx.executor if self.ctx is not None else None
        if hasattr(executor, "stall_report"):
            out.update(executor.stall_report())
        return out
