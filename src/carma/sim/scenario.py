"""Scenario files: the road, the vehicles, traffic, radio, events and the run length.

A scenario is YAML, validated when loaded into :class:`Scenario` (unknown keys, wrong
types and out-of-range values are rejected with ``FILE: key 'a.b[2].c': reason``, a
:class:`carma.sim.errors.ScenarioError`, which is a ``ConfigError``).  Shipped scenarios
live in ``src/carma/data/scenarios/<name>.yaml`` and are found by name.

This module is the file format and its validation.  The checks against the road and the
route files live in :mod:`carma.sim.scenario_checks` (:func:`resolve_route`,
:func:`check_placement`), building the world in :mod:`carma.sim.scenario_build`
(:func:`build_world`); both are re-exported here.

Schema (every key but ``name`` and ``road`` optional)::

    name: freeway_idm
    description: one CARMA vehicle in IDM traffic
    road: freeway_straight            # carma.sim.road_catalog.ROADS
    duration_s: 120.0
    step_s: 0.1                       # fixed world step
    world: {collision_policy: stop, surroundings_range_m: 300, world_state_rate_hz: 10,
            signal_rate_hz: 10}
    radio:
      dsrc: {range_m: 300, base_loss: 0.0, distance_loss_exponent: 6, latency_s: 0.002,
             jitter_s: 0.001}
      cellular: {setup_delay_s: 3.0, setup_jitter_s: 0.0, latency_s: 0.06, jitter_s: 0.02,
                 loss: 0.0}
    infrastructure:                   # fixed radio nodes (RSUs) and the apps they run
      - {id: rsu1, downtrack_m: 600, offset_m: 12,
         apps: [{app: signal_controller, mode: actuated}]}   # carma.infrastructure.app
    vehicles:                         # CARMA vehicles and named human-driven ones
      - id: veh1
        type: carma                   # carma | human
        lane: 1                       # road lane, 0 = rightmost
        downtrack_m: 200              # front bumper along the road
        speed_mps: 25
        route: freeway_straight       # CARMA: route name (looked up in config.route.route_directory,
                                      # default the shipped routes) or a route file path
        config: {}                    # CARMA: free-form vehicle stack configuration
                                      # (operator: {engage_at_s, disengage_at_s, reengage,
                                      #  speed_limits: [{at_s, speed_mps, accel_mps2, decel_mps2}], ...})
        acc_switch_on: true
        dynamics: {length_m, width_m, max_accel_mps2, max_decel_mps2, jerk_limit_mps3,
                   actuator_lag_s, speed_gain_per_s, command_timeout_s}
        driver: {desired_speed_mps, reaction_time_s, reaction_jitter_s, lane_change_duration_s,
                 safe_decel_mps2, prompt_timeout_s, override_ttc_s, brake_tap_decel_mps2,
                 brake_tap_duration_s, takeover_reaction_s, low_speed_merge_mps,
                 merge_follower_reaction_s, idm: {...}}
        mobil: null                   # human type: MOBIL parameters to change lanes itself
    traffic:                          # anonymous non-connected IDM/MOBIL traffic
      dynamics: {...}
      idm: {time_headway_s, max_accel_mps2, comfortable_decel_mps2, min_gap_m, delta}
      mobil: {politeness, safe_decel_mps2, threshold_mps2, keep_right_bias_mps2,
              lane_change_duration_s, cooldown_s}       # null: no lane changes
      initial: {vehicles_per_km: 15, speed_mps: 25, lanes: [0, 1, 2],
                desired_speed_factor_mean: 1.0, desired_speed_factor_std: 0.1}
      flows:
        - {lane: 0, rate_vph: 1200, entry_speed_mps: 25, desired_speed_factor_mean: 1.0,
           desired_speed_factor_std: 0.1}

A CARMA vehicle's plant in the world is built from its vehicle characteristics (the stack
config's ``vehicle`` file plus ``config.characteristics``), the same limits its platform
uses.  On a CARMA vehicle the ``dynamics`` keys that are characteristics (``length_m``,
``width_m``, ``max_accel_mps2``, ``max_decel_mps2``, ``jerk_limit_mps3`` ->
``max_jerk_mps3``, ``actuator_lag_s``) are moved into ``config.characteristics`` when the
scenario is loaded (setting one in both places is an error); ``speed_gain_per_s`` and
``command_timeout_s`` stay world-only.

Checked at load: every vehicle's footprint lies on its lane, vehicles in one lane do not
overlap, and a CARMA vehicle's route lies on the scenario's road (the error gives the
waypoint and the distance by which it misses).

    events:
      - {type: speed_disturbance, vehicle: lead, at_s: 60, target_speed_mps: 20,
         change_rate_mps2: 2, hold_s: 20, return_rate_mps2: 1, return_speed_mps: 25}
      - {type: brake_tap, vehicle: veh1, at_s: 30}
      - {type: acc_switch, vehicle: veh1, at_s: 40, "on": false}
      - {type: driver_fault, vehicle: veh1, at_s: 50, device: gnss, kind: dropout, duration_s: 5}
      - {type: radio_degradation, at_s: 70, duration_s: 10, extra_loss: 0.5, range_scale: 0.5,
         extra_latency_s: 0.05, nodes: [veh1], channel: dsrc}

A ``speed_disturbance`` on a human-driven vehicle is a scripted profile the world drives.
On a CARMA vehicle it becomes the vehicle's operator schedule (``config.operator.speed_limits``,
beside any given there; :func:`operator_speed_limits`): the platform slows down and comes
back through its public input, the operator's speed limit, then the limit in force before
(if any) holds again; the world only announces the event.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

from carma.core.errors import ConfigError
from carma.core.params import load_yaml, validate_params
from carma.sim.errors import RoadError, ScenarioError
from carma.sim.events import AccSwitch, BrakeTap, DriverFault, SpeedDisturbance
from carma.sim.operator import SpeedLimitEntry
from carma.sim.radio import CellularConfig, Degradation, DsrcConfig
from carma.sim.road_catalog import ROADS, get_road
from carma.sim.roads import Road
from carma.sim.scenario_build import build_world, dynamics_from_characteristics
from carma.sim.scenario_checks import (
    ROUTE_ON_ROAD_TOLERANCE_M,
    ResolvedRoute,
    _fail,
    check_placement,
    check_route_on_road,
    resolve_route,
)
from carma.sim.traffic import IdmParams, MobilParams
from carma.sim.vehicles import (
    FlowSpec,
    HumanDriverParams,
    InitialTraffic,
    VehicleDynamics,
)

__all__ = [
    "SCENARIOS_DIR",
    "CHARACTERISTIC_DYNAMICS_KEYS",
    "ROUTE_ON_ROAD_TOLERANCE_M",
    "ResolvedRoute",
    "resolve_route",
    "check_route_on_road",
    "check_placement",
    "dynamics_from_characteristics",
    "Scenario",
    "VehicleSpec",
    "InfrastructureSpec",
    "TrafficSpec",
    "WorldSpec",
    "RadioSpec",
    "load_scenario",
    "parse_scenario",
    "scenario_names",
    "operator_speed_limits",
    "build_world",
]

SCENARIOS_DIR = Path(__file__).resolve().parent.parent / "data" / "scenarios"


def _traffic_dynamics() -> VehicleDynamics:
    return VehicleDynamics(actuator_lag_s=0.0, max_decel_mps2=9.0)


@dataclass(frozen=True)
class WorldSpec:
    collision_policy: Literal["stop", "continue"] = "stop"
    surroundings_range_m: float = field(default=300.0, metadata={"min": 1.0, "unit": "m"})
    world_state_rate_hz: float = field(default=10.0, metadata={"min": 0.0, "unit": "Hz"})
    signal_rate_hz: float = field(default=10.0, metadata={"min": 0.0, "unit": "Hz"})


@dataclass(frozen=True)
class RadioSpec:
    dsrc: DsrcConfig = field(default_factory=DsrcConfig)
    cellular: CellularConfig = field(default_factory=CellularConfig)


@dataclass(frozen=True)
class InfrastructureSpec:
    """A fixed radio node at road coordinates (``offset_m`` left of the reference line)
    and the infrastructure applications it runs (``apps``: ``{app: NAME, ...params}``
    entries, see :mod:`carma.infrastructure.app`; none by default)."""

    id: str
    downtrack_m: float
    offset_m: float = 0.0
    apps: list[dict[str, Any]] = field(default_factory=list)


@dataclass(frozen=True)
class VehicleSpec:
    """A CARMA or named human-driven vehicle; for CARMA vehicles this is what the
    vehicle factory receives (id, route, initial lane / position / speed, config)."""

    id: str
    type: Literal["carma", "human"] = "carma"
    lane: int = field(default=0, metadata={"min": 0})
    downtrack_m: float = field(default=0.0, metadata={"min": 0.0, "unit": "m"})
    speed_mps: float = field(default=0.0, metadata={"min": 0.0, "unit": "m/s"})
    route: str | None = None
    config: dict[str, Any] = field(default_factory=dict)
    acc_switch_on: bool = True
    dynamics: VehicleDynamics = field(default_factory=VehicleDynamics)
    driver: HumanDriverParams = field(default_factory=HumanDriverParams)
    mobil: MobilParams | None = None


@dataclass(frozen=True)
class InitialSpec:
    vehicles_per_km: float = field(metadata={"min": 1e-6, "unit": "veh/km/lane"})
    speed_mps: float = field(metadata={"min": 0.0, "unit": "m/s"})
    lanes: list[int] = field(default_factory=list)
    desired_speed_factor_mean: float = field(default=1.0, metadata={"min": 0.1})
    desired_speed_factor_std: float = field(default=0.1, metadata={"min": 0.0})


@dataclass(frozen=True)
class FlowEntry:
    lane: int = field(metadata={"min": 0})
    rate_vph: float = field(metadata={"min": 1e-6, "unit": "veh/h"})
    entry_speed_mps: float = field(metadata={"min": 0.0, "unit": "m/s"})
    desired_speed_factor_mean: float = field(default=1.0, metadata={"min": 0.1})
    desired_speed_factor_std: float = field(default=0.1, metadata={"min": 0.0})


@dataclass(frozen=True)
class TrafficSpec:
    dynamics: VehicleDynamics = field(default_factory=_traffic_dynamics)
    idm: IdmParams = field(default_factory=IdmParams)
    mobil: MobilParams | None = field(default_factory=MobilParams)
    initial: InitialSpec | None = None
    flows: list[FlowEntry] = field(default_factory=list)

    def initial_traffic(self) -> InitialTraffic | None:
        if self.initial is None:
            return None
        i = self.initial
        return InitialTraffic(i.vehicles_per_km, i.speed_mps, tuple(i.lanes),
                              i.desired_speed_factor_mean, i.desired_speed_factor_std,
                              self.dynamics, self.idm, self.mobil)

    def flow_specs(self) -> list[FlowSpec]:
        return [FlowSpec(f.lane, f.rate_vph, f.entry_speed_mps, f.desired_speed_factor_mean,
                         f.desired_speed_factor_std, self.dynamics, self.idm, self.mobil)
                for f in self.flows]


@dataclass(frozen=True)
class _SpeedDisturbanceEntry:
    type: str
    vehicle: str
    at_s: float = field(metadata={"min": 0.0, "unit": "s"})
    target_speed_mps: float = field(metadata={"min": 0.0, "unit": "m/s"})
    change_rate_mps2: float = field(default=2.0, metadata={"min": 1e-6})
    hold_s: float = field(default=20.0, metadata={"min": 0.0})
    return_rate_mps2: float = field(default=1.0, metadata={"min": 1e-6})
    return_speed_mps: float | None = None

    def build(self) -> SpeedDisturbance:
        return SpeedDisturbance(self.vehicle, self.at_s, self.target_speed_mps,
                                self.change_rate_mps2, self.hold_s, self.return_rate_mps2,
                                self.return_speed_mps)


@dataclass(frozen=True)
class _BrakeTapEntry:
    type: str
    vehicle: str
    at_s: float = field(metadata={"min": 0.0})

    def build(self) -> BrakeTap:
        return BrakeTap(self.vehicle, self.at_s)


@dataclass(frozen=True)
class _AccSwitchEntry:
    type: str
    vehicle: str
    at_s: float = field(metadata={"min": 0.0})
    on: bool = False

    def build(self) -> AccSwitch:
        return AccSwitch(self.vehicle, self.at_s, self.on)


@dataclass(frozen=True)
class _DriverFaultEntry:
    type: str
    vehicle: str
    at_s: float = field(metadata={"min": 0.0})
    device: str = "gnss"
    kind: str = "dropout"
    duration_s: float = field(default=0.0, metadata={"min": 0.0})

    def build(self) -> DriverFault:
        return DriverFault(self.vehicle, self.at_s, self.device, self.kind, self.duration_s)


@dataclass(frozen=True)
class _RadioDegradationEntry:
    type: str
    at_s: float = field(metadata={"min": 0.0})
    duration_s: float = field(metadata={"min": 0.0})
    extra_loss: float = field(default=0.0, metadata={"min": 0.0, "max": 1.0})
    range_scale: float = field(default=1.0, metadata={"min": 0.0})
    extra_latency_s: float = field(default=0.0, metadata={"min": 0.0})
    nodes: list[str] = field(default_factory=list)
    channel: Literal["dsrc", "cellular", "all"] = "all"

    def build(self) -> Degradation:
        return Degradation(self.at_s, self.at_s + self.duration_s, self.extra_loss,
                           self.range_scale, self.extra_latency_s, frozenset(self.nodes),
                           self.channel)


@dataclass(frozen=True)
class _CutInEntry:
    type: str
    vehicle: str
    at_s: float = field(metadata={"min": 0.0, "unit": "s"})
    cutter: str = ""
    time_gap_s: float = field(default=0.5, metadata={"min": 1e-3, "unit": "s"})
    duration_s: float = field(default=2.5, metadata={"min": 1e-3, "unit": "s"})

    def build(self):
        from carma.sim.events import CutIn

        return CutIn(self.vehicle, self.at_s, self.cutter, self.time_gap_s, self.duration_s)


_EVENT_TYPES = {
    "speed_disturbance": _SpeedDisturbanceEntry,
    "brake_tap": _BrakeTapEntry,
    "acc_switch": _AccSwitchEntry,
    "driver_fault": _DriverFaultEntry,
    "radio_degradation": _RadioDegradationEntry,
    "cut_in": _CutInEntry,
}


@dataclass(frozen=True)
class _ScenarioFile:
    name: str
    road: str
    description: str = ""
    duration_s: float = field(default=60.0, metadata={"min": 1e-3, "unit": "s"})
    step_s: float = field(default=0.1, metadata={"min": 1e-4, "max": 1.0, "unit": "s"})
    world: WorldSpec = field(default_factory=WorldSpec)
    radio: RadioSpec = field(default_factory=RadioSpec)
    infrastructure: list[InfrastructureSpec] = field(default_factory=list)
    vehicles: list[VehicleSpec] = field(default_factory=list)
    traffic: TrafficSpec = field(default_factory=TrafficSpec)
    events: list[dict[str, Any]] = field(default_factory=list)


@dataclass(frozen=True)
class Scenario:
    """A validated scenario (see the module docstring for the file schema)."""

    name: str
    description: str
    road: Road
    duration_s: float
    step_s: float
    world: WorldSpec
    radio: RadioSpec
    infrastructure: tuple[InfrastructureSpec, ...]
    vehicles: tuple[VehicleSpec, ...]
    traffic: TrafficSpec
    events: tuple[SpeedDisturbance | BrakeTap | AccSwitch | DriverFault, ...]
    degradations: tuple[Degradation, ...]
    source: str = "<scenario>"

    @property
    def carma_vehicles(self) -> tuple[VehicleSpec, ...]:
        return tuple(v for v in self.vehicles if v.type == "carma")

    def replace(self, **changes: Any) -> "Scenario":
        return dataclasses.replace(self, **changes)

    def with_vehicle_dynamics(self, dynamics: dict[str, VehicleDynamics]) -> "Scenario":
        """The scenario with the plants of the named vehicles replaced (e.g. CARMA vehicles'
        plants built from their characteristics); placement is checked again."""
        unknown = sorted(set(dynamics) - {v.id for v in self.vehicles})
        if unknown:
            raise ScenarioError(f"{self.source}: no vehicle {unknown[0]!r} to give dynamics to")
        vehicles = tuple(dataclasses.replace(v, dynamics=dynamics[v.id]) if v.id in dynamics else v
                         for v in self.vehicles)
        check_placement(self.road, vehicles, self.source)
        return dataclasses.replace(self, vehicles=vehicles)


def scenario_names() -> list[str]:
    """Names of the shipped scenarios."""
    return sorted(p.stem for p in SCENARIOS_DIR.glob("*.yaml"))


def load_scenario(name_or_path: str | Path) -> Scenario:
    """Load and validate a scenario: a path to a YAML file, or the name of a shipped one."""
    path = Path(name_or_path)
    if not path.suffix and not path.exists():
        path = SCENARIOS_DIR / f"{name_or_path}.yaml"
        if not path.exists():
            raise ScenarioError(f"{name_or_path}: no such scenario (shipped: "
                                f"{', '.join(scenario_names()) or 'none'})")
    try:
        data = load_yaml(path, what="scenario file")
    except ScenarioError:
        raise
    except ConfigError as exc:
        raise ScenarioError(str(exc)) from exc
    return parse_scenario(data, str(path))


def parse_scenario(data: dict[str, Any], source: str = "<scenario>") -> Scenario:
    """Validate a scenario mapping (as read from YAML); ``source`` names it in errors."""
    try:
        raw = validate_params(_ScenarioFile, data, source)
    except ScenarioError:
        raise
    except ConfigError as exc:
        raise ScenarioError(str(exc)) from exc
    try:
        road = get_road(raw.road)
    except RoadError:
        raise _fail(source, "road", f"unknown road {raw.road!r} (known: {', '.join(sorted(ROADS))})") from None
    ids: set[str] = set()
    vehicles = []
    raw_vehicles = data.get("vehicles") or [] if isinstance(data, dict) else []
    for k, v in enumerate(raw.vehicles):
        where = f"vehicles[{k}]"
        if not v.id or "/" in v.id or " " in v.id:
            raise _fail(source, f"{where}.id", f"{v.id!r} must be non-empty, without '/' or spaces")
        if v.id in ids:
            raise _fail(source, f"{where}.id", f"duplicate id {v.id!r}")
        ids.add(v.id)
        if v.lane >= road.lane_count:
            raise _fail(source, f"{where}.lane", f"road {road.name} has lanes 0..{road.lane_count - 1}")
        if v.type == "carma":
            given = raw_vehicles[k].get("dynamics") if k < len(raw_vehicles) else None
            v = _move_dynamics_to_characteristics(v, given if isinstance(given, dict) else {}, source, where)
            route_config = v.config.get("route") if isinstance(v.config.get("route"), dict) else {}
            resolved = resolve_route(road, v, route_config, source, where)
            v = dataclasses.replace(v, route=resolved.route)
        elif v.route is not None or v.config:
            raise _fail(source, f"{where}", "route and config are for carma vehicles only")
        vehicles.append(v)
    check_placement(road, vehicles, source)
    infra_ids = set()
    for k, node in enumerate(raw.infrastructure):
        if not node.id or "/" in node.id or node.id in ids or node.id in infra_ids:
            raise _fail(source, f"infrastructure[{k}].id", f"{node.id!r} is empty, has '/' or is taken")
        infra_ids.add(node.id)
    if any(node.apps for node in raw.infrastructure):
        from carma.infrastructure.app import InfrastructureAppError, check_infrastructure_apps

        try:
            check_infrastructure_apps(raw.infrastructure, source)
        except InfrastructureAppError as exc:
            raise ScenarioError(str(exc)) from exc
    for k, f in enumerate(raw.traffic.flows):
        if f.lane >= road.lane_count:
            raise _fail(source, f"traffic.flows[{k}].lane", f"road {road.name} has lanes 0..{road.lane_count - 1}")
    if raw.traffic.initial is not None:
        for lane in raw.traffic.initial.lanes:
            if not 0 <= lane < road.lane_count:
                raise _fail(source, "traffic.initial.lanes", f"no lane {lane} on road {road.name}")
    carma_ids = {v.id for v in vehicles if v.type == "carma"}
    events, degradations = [], []
    for k, entry in enumerate(raw.events):
        where = f"events[{k}]"
        kind = entry.get("type") if isinstance(entry, dict) else None
        schema = _EVENT_TYPES.get(kind)
        if schema is None:
            raise _fail(source, f"{where}.type", f"{kind!r} is not one of {', '.join(_EVENT_TYPES)}")
        try:
            spec = validate_params(schema, entry, source, prefix=where)
            built = spec.build()
        except ConfigError as exc:
            raise ScenarioError(str(exc)) from exc
        except ValueError as exc:
            raise _fail(source, where, str(exc)) from exc
        if isinstance(built, Degradation):
            unknown = [n for n in built.nodes if n not in carma_ids and n not in infra_ids]
            if unknown:
                raise _fail(source, f"{where}.nodes", f"{unknown[0]!r} is not a CARMA vehicle or "
                                                      "infrastructure id")
            degradations.append(built)
            continue
        allowed = ids if isinstance(built, SpeedDisturbance) else carma_ids
        if built.vehicle_id not in allowed:
            what = "named vehicle" if isinstance(built, SpeedDisturbance) else "CARMA vehicle"
            raise _fail(source, f"{where}.vehicle", f"{built.vehicle_id!r} is not a {what} of this scenario")
        if isinstance(built, SpeedDisturbance) and built.vehicle_id in carma_ids:
            k_vehicle = next(n for n, v in enumerate(vehicles) if v.id == built.vehicle_id)
            vehicles[k_vehicle] = _with_operator_speed_limits(vehicles[k_vehicle], built, source,
                                                              f"vehicles[{k_vehicle}]")
        events.append(built)
    return Scenario(raw.name, raw.description, road, raw.duration_s, raw.step_s, raw.world,
                    raw.radio, tuple(raw.infrastructure), tuple(vehicles), raw.traffic,
                    tuple(events), tuple(degradations), source)


def operator_speed_limits(disturbance: SpeedDisturbance, initial_speed_mps: float,
                          before: SpeedLimitEntry | None = None) -> list[dict[str, Any]]:
    """A CARMA vehicle's ``speed_disturbance`` as its operator's speed-limit schedule
    (``config.operator.speed_limits`` entries, see :class:`carma.sim.operator.SpeedLimitEntry`).

    The profile is the one the world drives a human-driven vehicle through, timed from the
    vehicle's initial scenario speed ``v0`` (``initial_speed_mps``), the speed it is taken to
    have at ``at_s``:

    - at ``at_s``: the limit ``target_speed_mps``, reached at ``change_rate_mps2``;
    - at ``at_s + |v0 - target| / change_rate + hold_s``: the limit ``return_speed_mps``
      (default ``v0``), reached at ``return_rate_mps2``;
    - once back, ``|return - target| / return_rate`` later: the operator's limit in force
      before the disturbance (``before``, an entry of the given schedule) again, or none
      (cleared: the route's limits apply again).
    """
    d = disturbance
    v_return = d.return_speed_mps if d.return_speed_mps is not None else float(initial_speed_mps)
    t_return = d.start_s + abs(initial_speed_mps - d.target_speed_mps) / d.change_rate_mps2 + d.hold_s
    t_back = t_return + abs(v_return - d.target_speed_mps) / d.return_rate_mps2
    restored: dict[str, Any] = {"at_s": t_back, "speed_mps": None}
    if before is not None and before.speed_mps is not None:
        restored.update(speed_mps=before.speed_mps, accel_mps2=before.accel_mps2, decel_mps2=before.decel_mps2)
    return [
        {"at_s": d.start_s, "speed_mps": d.target_speed_mps, "accel_mps2": d.change_rate_mps2,
         "decel_mps2": d.change_rate_mps2},
        {"at_s": t_return, "speed_mps": v_return, "accel_mps2": d.return_rate_mps2,
         "decel_mps2": d.return_rate_mps2},
        restored,
    ]


def _with_operator_speed_limits(v: VehicleSpec, disturbance: SpeedDisturbance, source: str,
                                where: str) -> VehicleSpec:
    """``v`` with ``disturbance`` added to its operator's ``speed_limits`` (the entries given
    there are checked here, so a bad one is reported against the scenario file)."""
    config = dict(v.config)
    operator = config.get("operator") or {}
    if not isinstance(operator, dict):
        raise _fail(source, f"{where}.config.operator", "expected a mapping")
    given = operator.get("speed_limits") or []
    if not isinstance(given, list):
        raise _fail(source, f"{where}.config.operator.speed_limits", "expected a list")
    try:
        entries = [validate_params(SpeedLimitEntry, e, source, prefix=f"{where}.config.operator.speed_limits[{j}]")
                   for j, e in enumerate(given)]
    except ScenarioError:
        raise
    except ConfigError as exc:
        raise ScenarioError(str(exc)) from exc
    before = max((e for e in entries if e.at_s <= disturbance.start_s), key=lambda e: e.at_s, default=None)
    added = operator_speed_limits(disturbance, v.speed_mps, before)
    config["operator"] = {**operator, "speed_limits": [*given, *added]}
    return dataclasses.replace(v, config=config)


# dynamics key -> VehicleCharacteristics key, for CARMA vehicles
CHARACTERISTIC_DYNAMICS_KEYS = {
    "length_m": "length_m",
    "width_m": "width_m",
    "max_accel_mps2": "max_accel_mps2",
    "max_decel_mps2": "max_decel_mps2",
    "jerk_limit_mps3": "max_jerk_mps3",
    "actuator_lag_s": "actuator_lag_s",
}


def _move_dynamics_to_characteristics(v: VehicleSpec, given: dict[str, Any], source: str,
                                      where: str) -> VehicleSpec:
    """A CARMA vehicle's limits come from its characteristics: the ``dynamics`` keys that
    are characteristics go into ``config.characteristics`` (one place, one meaning)."""
    moved = {CHARACTERISTIC_DYNAMICS_KEYS[key]: value for key, value in given.items()
             if key in CHARACTERISTIC_DYNAMICS_KEYS}
    if not moved:
        return v
    config = dict(v.config)
    existing = config.get("characteristics") or {}
    if not isinstance(existing, dict):
        raise _fail(source, f"{where}.config.characteristics", "expected a mapping")
    for dyn_key, char_key in CHARACTERISTIC_DYNAMICS_KEYS.items():
        if dyn_key in given and char_key in existing:
            raise _fail(source, f"{where}.dynamics.{dyn_key}",
                        f"also set as config.characteristics.{char_key}; a CARMA vehicle's limits "
                        "belong in config.characteristics only")
    config["characteristics"] = {**existing, **moved}
    return dataclasses.replace(v, config=config)


