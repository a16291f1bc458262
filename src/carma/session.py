"""A scenario session: the simulated world plus a full CARMA platform per CARMA vehicle,
a simulated operator for each, and the metric collectors that feed the report.

Used by ``carma sim run`` and ``make run``; tests use it to assert physical outcomes.

Each CARMA vehicle's configuration is layered (the scenario's ``config``, then ``--set``)
and loaded once, before anything runs; from it come the vehicle's characteristics (the
world builds the vehicle's plant from them, so ``--set veh1.vehicle=truck`` gives a truck
in the world too) and its route (one file, found once, handed to every node that needs
it).  A node that fails to configure or activate stops the session before it runs
(:class:`StackConfigureError`, one line per vehicle and node).  :meth:`Session.stop` (safe
from a signal handler) ends a run at the next step; the report is then marked
``"interrupted": true`` and covers the simulated time reached.
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass
from typing import Any, Callable, Iterable

from carma.core.errors import CarmaError, ConfigError
from carma.core.params import parse_set_arguments

__all__ = ["run_session", "build_session", "prepare_vehicles", "PreparedVehicle", "Session",
           "StackConfigureError", "ProgressCallback"]

ProgressCallback = Callable[[float, float, float], None]
"""``progress(sim_time_s, duration_s, wall_time_s)``, called after every chunk of a run."""

CHUNK_S = 0.5
"""Simulated seconds run between checks for a stop request and progress reports."""


class StackConfigureError(CarmaError):
    """A CARMA vehicle's node failed to configure or activate: the run would be a lie.

    ``failures`` are one-line strings (``veh1: guidance failed to configure: ...``);
    ``report`` is the report of the session that did not run (no simulated time)."""

    exit_code = 3

    def __init__(self, failures: list[str], report: dict[str, Any]) -> None:
        super().__init__("; ".join(failures))
        self.failures = failures
        self.report = report


@dataclass
class PreparedVehicle:
    """One CARMA vehicle's loaded configuration, before any node exists."""

    spec: Any  # carma.sim.scenario.VehicleSpec
    source: str
    origins: dict[str, str]
    operator: dict[str, Any]
    config: Any  # carma.platform.StackConfig
    characteristics: Any  # carma.core.vehicle.VehicleCharacteristics
    route: Any  # carma.sim.scenario.ResolvedRoute


def _split_overrides(overrides: Iterable[str], vehicle_ids: list[str]) -> dict[str, list[tuple[str, dict]]]:
    by_vehicle: dict[str, list[tuple[str, dict]]] = {v: [] for v in vehicle_ids}
    for source, data in parse_set_arguments(overrides):
        (vehicle, rest), = data.items()
        if vehicle not in by_vehicle:
            raise ConfigError(f"{source}: no CARMA vehicle {vehicle!r} in the scenario "
                              f"(CARMA vehicles: {', '.join(vehicle_ids) or 'none'})")
        if not isinstance(rest, dict):
            raise ConfigError(f"{source}: expected VEHICLE.SECTION.KEY=VALUE")
        by_vehicle[vehicle].append((source, rest))
    return by_vehicle


def prepare_vehicles(scenario: Any, overrides: Iterable[str] = ()) -> dict[str, PreparedVehicle]:
    """Load every CARMA vehicle's configuration (scenario ``config``, then ``--set``):
    stack config, characteristics and route.  Raises ``ConfigError`` naming the layer
    and key of the first problem."""
    from carma.core.params import ConfigLayers
    from carma.platform import load_stack_config, stack_characteristics
    from carma.sim.scenario import resolve_route

    ids = [spec.id for spec in scenario.carma_vehicles]
    extra = _split_overrides(overrides, ids)
    prepared: dict[str, PreparedVehicle] = {}
    for k, spec in enumerate(scenario.vehicles):
        if spec.type != "carma":
            continue
        source = f"{scenario.source or scenario.name}: vehicles[{spec.id}].config"
        layers = ConfigLayers().add(source, spec.config)
        for layer_source, data in extra[spec.id]:
            layers.add(layer_source, data)
        raw = dict(layers.merged)
        operator = raw.pop("operator", {}) or {}
        config = load_stack_config(raw, source)
        characteristics = stack_characteristics(config, source)
        route = resolve_route(scenario.road, spec, config.route, scenario.source, f"vehicles[{k}]")
        # Every node finds the same file: the route node and guidance load route_name from
        # route_directory, the platform hands the same route to the metrics.
        config.route = dict(config.route, route_name=route.route_name)
        if route.route_directory is not None:
            config.route["route_directory"] = route.route_directory
        prepared[spec.id] = PreparedVehicle(spec, source, dict(layers.origins), operator, config,
                                            characteristics, route)
    return prepared


def _vehicle_dynamics(scenario: Any, prepared: dict[str, PreparedVehicle]) -> Any:
    """The scenario with each CARMA vehicle's plant built from its characteristics."""
    from carma.sim.scenario import dynamics_from_characteristics

    dynamics = {vid: dynamics_from_characteristics(p.spec.dynamics, p.characteristics)
                for vid, p in prepared.items()}
    return scenario.with_vehicle_dynamics(dynamics)


class Session:
    """A built scenario session: ``run()`` it once, ``stop()`` it from anywhere.

    Lockstep (``carma.sim.distributed``): ``lockstep=True`` delivers messages between
    partitions (the world, each CARMA vehicle) at the barriers, in one order, so that the
    run is the same in one process and over workers; ``hosted`` (vehicle ids) builds only
    those vehicles' stacks and ``host_world=False`` leaves out the world, the
    infrastructure and the scenario-wide metrics (a worker); ``barrier`` and
    ``finish_hook`` are set by a coordinator or a worker."""

    def __init__(self, scenario: Any, *, seed: int = 1, step_s: float | None = None,
                 overrides: Iterable[str] = (), platform: bool = True, log_file: str | None = None,
                 realtime: bool = False, transport: str = "inproc",
                 transport_options: dict[str, Any] | None = None, record: str | None = None,
                 record_topics: Iterable[str] | None = None, lockstep: bool = False,
                 hosted: Iterable[str] | None = None, host_world: bool = True) -> None:
        from carma.platform import add_vehicle_stack
        from carma.report.metrics import VehicleMetrics
        from carma.report.platoon import PlatoonMetrics
        from carma.sim.operator import SimOperatorNode
        from carma.sim.runner import ScenarioRunner, load_scenario

        scenario = load_scenario(scenario) if not hasattr(scenario, "carma_vehicles") else scenario
        prepared = prepare_vehicles(scenario, overrides)
        scenario = _vehicle_dynamics(scenario, prepared)
        self.prepared = prepared
        # Lockstep delivery (carma.sim.distributed): messages between partitions (the world,
        # each CARMA vehicle) at barriers (carma.sim.distributed.schedule), in one defined
        # order, so that the run is the same in one process and spread over workers.
        if lockstep and (realtime or transport != "inproc"):
            raise ConfigError("session: lockstep delivery needs the simulated clock and the inproc transport")
        self.lockstep = bool(lockstep)
        self.hosted = set(prepared) if hosted is None else set(hosted)
        unknown = sorted(self.hosted - set(prepared))
        if unknown:
            raise ConfigError(f"session: hosted vehicles {', '.join(unknown)} are not CARMA vehicles of the scenario")
        self.host_world = host_world
        if not host_world and not self.lockstep:
            raise ConfigError("session: a process without the world runs only in lockstep")
        self.lockstep_transport = None
        self.lockstep_substeps = 1  # barriers strictly inside each world step (carma.sim.distributed.schedule)
        self.barrier: Callable[[int], bool] | None = None  # set by a distributed coordinator or worker
        self.finish_hook: Callable[[], None] | None = None  # runs after the loop, before the report
        self.remote_vehicle_reports: dict[str, dict[str, Any]] = {}
        self.remote_failures: list[tuple[list[list[str]], list[str]]] = []  # from lockstep workers
        self.stacks: dict[str, Any] = {}
        self.operators: dict[str, Any] = {}
        self.vehicle_metrics: list[Any] = []
        self.interrupted = False
        self._stop_requested = False

        def factory(ctx: Any, spec: Any) -> None:
            if spec.id not in self.hosted:
                return
            p = prepared[spec.id]
            stack = add_vehicle_stack(ctx, spec.id, p.route.route_name, p.config, source=p.source,
                                      origins=p.origins)
            self.stacks[spec.id] = stack
            self.operators[spec.id] = ctx.add_node(SimOperatorNode, "operator", f"/{spec.id}/ui", p.operator,
                                                   params_source=f"{p.source}.operator")
            metric = VehicleMetrics(spec.id, stack.route, host_length_m=stack.characteristics.length_m)
            metric.attach(ctx)
            self.vehicle_metrics.append(metric)

        # Always attached with the platform; it reports nothing when no platooning data came.
        self.platoon_metrics = PlatoonMetrics(
            list(prepared), {vid: p.characteristics.length_m for vid, p in prepared.items()}) if platform else None
        # Signal approaches (stops, time stopped, red violations): on roads with signals only.
        from carma.report.signal import SignalMetrics

        self.signal_metrics = SignalMetrics() if scenario.road.signals else None
        # Ramp merges (success, time, min TTC, platoon joined): on scenarios with a ramp meter only.
        from carma.report.merge import MergeMetrics, ramp_lanes

        metered = any(app.get("app") == "ramp_meter" for node in scenario.infrastructure for app in (node.apps or ()))
        ramps = ramp_lanes(scenario.road)
        self.merge_metrics = MergeMetrics(ramps, {v.id: v.lane for v in scenario.carma_vehicles if v.lane in ramps}
                                          ) if platform and metered else None
        if not host_world:  # scenario-wide collectors live with the world
            self.platoon_metrics = self.signal_metrics = self.merge_metrics = None
        collectors = [m for m in (self.platoon_metrics, self.signal_metrics, self.merge_metrics) if m is not None]
        options: dict[str, Any] = {"transport": transport, "transport_options": transport_options or {}}
        if self.lockstep:
            from carma.sim.distributed.transport import LockstepTransport

            self.lockstep_transport = LockstepTransport([v.id for v in scenario.carma_vehicles])
            options = {"transport": self.lockstep_transport}
        self.recorder = None
        self.recording = None  # the RecordingSummary once the run ended
        if record:
            # The recorder taps the transport before any node exists, so it sees every
            # message from the first one (stamped with the context clock: simulated time,
            # or the wall clock in a real-time run).
            from carma.bag.recorder import Recorder
            from carma.core.transport import create_transport

            instance = (self.lockstep_transport if self.lockstep_transport is not None
                        else create_transport(transport, **(transport_options or {})))
            try:
                self.recorder = Recorder(record, topics=record_topics, time_source="wall" if realtime else "sim",
                                         metadata={"scenario": scenario.name, "seed": seed,
                                                   "scenario_source": scenario.source or "",
                                                   "overrides": json.dumps(list(overrides))})
            except BaseException:
                instance.close()
                raise
            self.recorder.attach(instance)
            options = {"transport": instance}
        if log_file:
            options["log_file"] = log_file
        self.runner = ScenarioRunner(scenario, seed, vehicle_factory=factory if platform else None,
                                     step_s=step_s, context_options=options, realtime=realtime,
                                     metrics=collectors, host_world=host_world)
        self.runner.stacks = self.stacks
        self.runner.vehicle_metrics = self.vehicle_metrics
        self.scenario = scenario

    # ------------------------------------------------------------------ control
    def stop(self) -> None:
        """Ask the run to end at the next step (safe to call from a signal handler)."""
        self._stop_requested = True
        ctx = self.runner.ctx
        if ctx is not None:
            ctx.stop()

    @property
    def stop_requested(self) -> bool:
        return self._stop_requested

    # ------------------------------------------------------------------ failures
    def _vehicle_and_node(self, fqn: str) -> tuple[str | None, str]:
        for vid, stack in self.stacks.items():
            for key, node in stack.nodes.items():
                if getattr(node, "fqn", None) == fqn:
                    return vid, key
        parts = [s for s in fqn.split("/") if s]
        if parts and parts[0] in self.prepared:
            return parts[0], "/".join(parts[1:]) or fqn
        return None, fqn

    def node_failures(self) -> list[dict[str, str]]:
        """Every lifecycle failure so far: vehicle (or ``None``), node, what, error."""
        ctx = self.runner.ctx
        out = []
        for fqn, what, error in (ctx.failures if ctx is not None else []):
            vehicle, node = self._vehicle_and_node(fqn)
            out.append({"vehicle": vehicle, "node": node, "fqn": fqn, "what": what, "error": error})
        return out

    @staticmethod
    def failure_line(failure: dict[str, str]) -> str:
        who = f"{failure['vehicle']}: {failure['node']}" if failure["vehicle"] else failure["node"]
        return f"{who} failed to {failure['what']}: {failure['error']}"

    # ------------------------------------------------------------------ running
    def run(self, duration_s: float | None = None, progress: ProgressCallback | None = None) -> dict[str, Any]:
        """Run for ``duration_s`` simulated seconds (default: the scenario's), or until
        :meth:`stop`; return the report.  Raises :class:`StackConfigureError`, before
        running, when a node failed to configure or activate."""
        from carma.sim.errors import SimError

        duration = self.scenario.duration_s if duration_s is None else duration_s
        if not duration > 0.0:
            raise SimError(f"runner: duration_s must be positive, got {duration}")
        try:
            ctx = self.runner.build()  # a node class raising in its constructor propagates from here
        except BaseException:
            self._close_recorder()
            raise
        if self.recorder is not None:
            self.recorder.add_metadata("clock", {"start_s": repr(ctx.now()), "step_s": repr(self.runner.world_node.step_s)})
            self.recorder.record_nodes(ctx)
        try:
            startup = [f for f in self.node_failures() if f["what"] in ("configure", "activate")]
            if startup:
                report = self._report(0.0)
                raise StackConfigureError([self.failure_line(f) for f in startup], report)
            origin = ctx.now()
            collectors = [*self.vehicle_metrics, *(m for m in (self.platoon_metrics, self.signal_metrics,
                                                                self.merge_metrics) if m is not None)]
            for metric in collectors:
                metric.time_origin_s = origin
            for operator in self.operators.values():
                operator.time_origin_s = origin
            self._origin_s = origin
            # A distributed run's start barrier: every worker has built its vehicles (the
            # loop's wall time starts after it, as it does after the build in one process).
            started = self.barrier is None or self.barrier(0)
            wall0 = time.monotonic()
            if started and self.lockstep:
                self._run_lockstep(ctx, origin, duration, progress, wall0)
            elif started:
                k = 0
                while not self._stop_requested:
                    k += 1
                    target = min(duration, k * CHUNK_S)
                    ctx.spin_until(origin + target)
                    if progress is not None:
                        progress(self._sim_time_s(), duration, time.monotonic() - wall0)
                    if target >= duration:
                        break
            if self.finish_hook is not None:
                self.finish_hook()
            self.interrupted = self._stop_requested and self._sim_time_s() < duration - 1e-9
            return self._report(time.monotonic() - wall0)
        finally:
            ctx.shutdown()
            self._close_recorder()

    def _run_lockstep(self, ctx: Any, origin: float, duration: float, progress: ProgressCallback | None,
                      wall0: float) -> None:
        """Barrier by barrier (:func:`carma.sim.distributed.barrier_times`): spin to the
        barrier's time, then exchange the cross-partition messages (in one process the
        transport merges and delivers them; in a distributed run ``self.barrier`` exchanges
        them with the other processes and returns False when the run must end)."""
        from carma.sim.distributed.schedule import barrier_times

        transport = self.lockstep_transport
        barrier = self.barrier
        if barrier is None:  # one process: the start barrier announces the subscriptions
            transport.add_subscriptions(transport.local_subscriptions())

            def barrier(_b: int) -> bool:
                transport.barrier()
                return True
        times = barrier_times(self.runner.step_s, duration, self.lockstep_substeps)
        every = max(1, int(round(CHUNK_S / self.runner.step_s)) * (self.lockstep_substeps + 1))
        for b, t in enumerate(times, start=1):
            if self._stop_requested:
                return
            ctx.spin_until(origin + t)
            if not barrier(b):
                return
            if progress is not None and (b % every == 0 or b == len(times)):
                progress(self._sim_time_s(), duration, time.monotonic() - wall0)
        if not self._stop_requested and (not times or times[-1] < duration):
            ctx.spin_until(origin + duration)

    def _close_recorder(self) -> None:
        if self.recorder is not None and not self.recorder.closed:
            self.recording = self.recorder.close()

    def _sim_time_s(self) -> float:
        if self.runner.world_node is None:  # a lockstep worker: the clock it reached
            ctx = self.runner.ctx
            return ctx.now() - getattr(self, "_origin_s", 0.0) if ctx is not None else 0.0
        world = self.runner.world_node.world
        return world.time_s - world.start_time_s

    def vehicle_reports(self) -> dict[str, dict[str, Any]]:
        """What this process knows of each CARMA vehicle it hosts: platform metrics,
        guidance's final state, node failures, callback errors, the operator's requests
        (a lockstep worker sends these to the coordinator at the end)."""
        out: dict[str, dict[str, Any]] = {}
        for metric in self.vehicle_metrics:
            out.setdefault(metric.vehicle_id, {}).update(metric.finish())
        failures = self.node_failures()
        callback_errors = list(self.runner.ctx.callback_errors) if self.runner.ctx else []
        for vid in self.prepared:
            stack = self.stacks.get(vid)
            if stack is None:  # world only (--no-platform), another process, or the build stopped
                continue
            v = out.setdefault(vid, {})
            v["vehicle"] = self.prepared[vid].config.vehicle
            guidance = stack.nodes.get("guidance")
            state_machine = getattr(guidance, "state_machine", None)
            if state_machine is not None:
                v["guidance_final_state"] = state_machine.state.name
            v["node_failures"] = [self.failure_line(f) for f in failures if f["vehicle"] == vid]
            v["callback_errors"] = [e for e in callback_errors if e.startswith(f"/{vid}/")]
            operator = self.operators.get(vid)
            if operator is not None and hasattr(operator, "disengagements"):
                v["operator"] = {"engage_requests": operator.requests, "last_answer": operator.last_answer}
        return out

    def failure_lists(self) -> tuple[list[list[str]], list[str]]:
        """This process's node failures ([fqn, what, error]) and callback errors."""
        ctx = self.runner.ctx
        failures = [[f["fqn"], f["what"], f["error"]] for f in self.node_failures()]
        return failures, list(ctx.callback_errors) if ctx is not None else []

    def _report(self, wall_time_s: float) -> dict[str, Any]:
        if not self.host_world:  # a lockstep worker: its vehicles' parts, for the coordinator
            failures, callback_errors = self.failure_lists()
            return {"vehicles": self.vehicle_reports(), "node_failures": failures,
                    "callback_errors": callback_errors, "sim_time_s": round(self._sim_time_s(), 9),
                    "interrupted": self.interrupted}
        report = self.runner.report(wall_time_s)
        report["interrupted"] = self.interrupted
        parts = dict(self.remote_vehicle_reports)
        parts.update(self.vehicle_reports())
        for vid in self.prepared:
            v = report["vehicles"].setdefault(vid, {})
            v.update(parts.get(vid, {}))
            v["vehicle"] = self.prepared[vid].config.vehicle
        failures, callback_errors = self.failure_lists()
        for remote in self.remote_failures:
            failures.extend(remote[0])
            callback_errors.extend(remote[1])
        if self.lockstep:
            # Per partition in the order the partition produced them: the same lists
            # whether the partitions ran in one process or several.
            part = self.lockstep_transport.partition_of
            failures.sort(key=lambda f: part(f[0]))
            callback_errors.sort(key=lambda e: part(e.split(":", 1)[0]))
        report["callback_errors"] = callback_errors
        if self.platoon_metrics is not None:  # top-level "platoons", per-vehicle "platooning"
            self.platoon_metrics.merge_into(report, report["metrics"].pop(self.platoon_metrics.name, {}))
        if self.signal_metrics is not None:  # top-level "signals", per-vehicle "signal_approaches"
            self.signal_metrics.merge_into(report, report["metrics"].pop(self.signal_metrics.name, {}))
        if self.merge_metrics is not None:  # top-level "merges", per-vehicle "merge" (after "platooning")
            self.merge_metrics.merge_into(report, report["metrics"].pop(self.merge_metrics.name, {}))
        report["node_failures"] = failures
        return report


def build_session(scenario: Any, *, seed: int = 1, step_s: float | None = None,
                  overrides: Iterable[str] = (), platform: bool = True, log_file: str | None = None,
                  realtime: bool = False, transport: str = "inproc",
                  transport_options: dict[str, Any] | None = None):
    """The runner, ready to run; ``runner.stacks`` maps vehicle ids to their stacks."""
    return Session(scenario, seed=seed, step_s=step_s, overrides=overrides, platform=platform,
                   log_file=log_file, realtime=realtime, transport=transport,
                   transport_options=transport_options).runner


def run_session(scenario: Any, *, seed: int = 1, duration_s: float | None = None,
                step_s: float | None = None, overrides: Iterable[str] = (), platform: bool = True,
                log_file: str | None = None, realtime: bool = False, transport: str = "inproc",
                transport_options: dict[str, Any] | None = None,
                progress: ProgressCallback | None = None) -> dict[str, Any]:
    """Run a scenario and return the report with per-vehicle platform metrics merged in.

    By default everything runs on the deterministic simulated clock in one process;
    ``realtime`` follows the wall clock and ``transport="zenoh"`` carries every topic over
    Zenoh (CDR payloads), so other processes (``carma topic echo``, a recorder) can tap it."""
    session = Session(scenario, seed=seed, step_s=step_s, overrides=overrides, platform=platform,
                      log_file=log_file, realtime=realtime, transport=transport,
                      transport_options=transport_options)
    return session.run(duration_s, progress)
