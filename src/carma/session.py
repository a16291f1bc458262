"""A scenario session: the simulated world plus a full CARMA platform per CARMA vehicle,
a simulated operator for each, and the metric collectors that feed the report.

Used by ``carma sim run`` and ``make run``; tests use it to assert physical outcomes.
"""

from __future__ import annotations

from typing import Any, Iterable

from carma.core.errors import ConfigError
from carma.core.params import parse_set_arguments

__all__ = ["run_session", "build_session"]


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


def build_session(scenario: Any, *, seed: int = 1, step_s: float | None = None,
                  overrides: Iterable[str] = (), platform: bool = True, log_file: str | None = None,
                  realtime: bool = False, transport: str = "inproc",
                  transport_options: dict[str, Any] | None = None):
    """The runner, ready to run; ``runner.stacks`` maps vehicle ids to their stacks."""
    from carma.core.params import ConfigLayers
    from carma.platform import add_vehicle_stack, load_stack_config
    from carma.report.metrics import VehicleMetrics
    from carma.sim.operator import SimOperatorNode
    from carma.sim.runner import ScenarioRunner, load_scenario

    scenario = load_scenario(scenario) if not hasattr(scenario, "carma_vehicles") else scenario
    ids = [spec.id for spec in scenario.carma_vehicles]
    extra = _split_overrides(overrides, ids)
    stacks: dict[str, Any] = {}
    metrics = []

    def factory(ctx: Any, spec: Any) -> None:
        source = f"{scenario.source or scenario.name}: vehicles[{spec.id}].config"
        layers = ConfigLayers().add(source, spec.config)
        for layer_source, data in extra[spec.id]:
            layers.add(layer_source, data)
        raw = dict(layers.merged)
        operator = raw.pop("operator", {})
        config = load_stack_config(raw, source)
        stack = add_vehicle_stack(ctx, spec.id, spec.route, config, source=source, origins=layers.origins)
        stacks[spec.id] = stack
        ctx.add_node(SimOperatorNode, "operator", f"/{spec.id}/ui", operator,
                     params_source=f"{source}.operator")
        metric = VehicleMetrics(spec.id, stack.route, host_length_m=stack.characteristics.length_m)
        metric.attach(ctx)
        metrics.append(metric)

    options: dict[str, Any] = {"transport": transport, "transport_options": transport_options or {}}
    if log_file:
        options["log_file"] = log_file
    runner = ScenarioRunner(scenario, seed, vehicle_factory=factory if platform else None,
                            step_s=step_s, context_options=options, realtime=realtime)
    runner.stacks = stacks
    runner.vehicle_metrics = metrics
    return runner


def run_session(scenario: Any, *, seed: int = 1, duration_s: float | None = None,
                step_s: float | None = None, overrides: Iterable[str] = (), platform: bool = True,
                log_file: str | None = None, realtime: bool = False, transport: str = "inproc",
                transport_options: dict[str, Any] | None = None) -> dict[str, Any]:
    """Run a scenario and return the report with per-vehicle platform metrics merged in.

    By default everything runs on the deterministic simulated clock in one process;
    ``realtime`` follows the wall clock and ``transport="zenoh"`` carries every topic over
    Zenoh (CDR payloads), so other processes (``carma topic echo``, a recorder) can tap it."""
    runner = build_session(scenario, seed=seed, step_s=step_s, overrides=overrides,
                           platform=platform, log_file=log_file, realtime=realtime,
                           transport=transport, transport_options=transport_options)
    report = runner.run(duration_s)
    for metric in runner.vehicle_metrics:
        report["vehicles"].setdefault(metric.vehicle_id, {}).update(metric.finish())
    for vid, stack in runner.stacks.items():
        guidance = stack.nodes.get("guidance")
        if guidance is not None:
            report["vehicles"][vid]["guidance_final_state"] = guidance.state_machine.state.name
    if runner.ctx is not None:
        report["node_failures"] = [list(f) for f in runner.ctx.failures]
        runner.ctx.shutdown()
    return report
