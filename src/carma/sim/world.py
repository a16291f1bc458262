"""The simulated world: vehicles on a road, signals, radio, collisions; fixed step.

:class:`World` is plain Python with no runtime dependency: ``World.step(dt)`` advances
everything by one fixed step.  All vehicles live in one struct-of-arrays (:class:`_Fleet`)
so car following, lane changing, integration and collision checks are vectorised with
numpy; per-vehicle Python state exists only for CARMA vehicles (commands, prompts,
override latch) and scripted disturbances.

Step order: scripted events -> entry flows -> leaders and accelerations (IDM, obstacles,
disturbances, robotic commands) -> lane-change decisions (MOBIL, prompted humans) ->
plant integration (lag, limits) -> lateral motion -> vehicles leaving -> collisions.

Position convention: ``s`` is the front bumper along the road; truth positions
(lat/lon, ENU) are the footprint centre.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from carma.sim.collision import overlapping_pairs
from carma.sim.errors import RoadError, SimError, UnknownVehicleError
from carma.sim.events import AccSwitch, BrakeTap, CutIn, DriverFault, SpeedDisturbance, WorldEvent
from carma.sim.radio import (
    CellularConfig,
    Degradation,
    Delivery,
    DsrcConfig,
    Frame,
    RadioChannel,
)
from carma.sim.rng import RngStreams
from carma.sim.roads import SIGNAL_RED, SIGNAL_YELLOW, Road
from carma.sim.traffic import FREE_GAP_M, NO_VEHICLE, LaneIndex, idm_accel
from carma.sim.vehicles import (
    KIND_CARMA,
    KIND_TRAFFIC,
    FlowSpec,
    HumanDriverParams,
    InitialTraffic,
    VehicleDynamics,
    VehicleSpawn,
)

__all__ = [
    "World",
    "WorldConfig",
    "VehicleTruth",
    "ObjectTruth",
    "SignalGroupState",
    "MODE_DISABLED",
    "MODE_SPEED",
    "MODE_ACCEL",
    "ACTION_LANE_CHANGE_LEFT",
    "ACTION_LANE_CHANGE_RIGHT",
    "ACTION_TAKE_CONTROL",
]

# Same numbers as SimActuatorCommand / UiInstruction constants.
MODE_DISABLED, MODE_SPEED, MODE_ACCEL = 0, 1, 2
ACTION_NONE, ACTION_LANE_CHANGE_LEFT, ACTION_LANE_CHANGE_RIGHT, ACTION_TAKE_CONTROL = 0, 1, 2, 3

_YELLOW_STOP_DECEL_MPS2 = 3.0  # a human stops at yellow if it needs no harder braking
_SIGNAL_SIGHT_M = 250.0
_MERGE_URGENCY_MPS2 = 1.0  # extra MOBIL incentive to leave a lane that ends


@dataclass(frozen=True, slots=True)
class WorldConfig:
    """World settings."""

    step_s: float = 0.1
    collision_policy: str = "stop"  # "stop": colliding vehicles halt; "continue": report only
    surroundings_range_m: float = 300.0

    def __post_init__(self) -> None:
        if not self.step_s > 0.0:
            raise SimError(f"world.step_s must be positive, got {self.step_s}")
        if self.collision_policy not in ("stop", "continue"):
            raise SimError(f"world.collision_policy {self.collision_policy!r} not stop/continue")
        if not self.surroundings_range_m > 0.0:
            raise SimError("world.surroundings_range_m must be positive")


@dataclass(frozen=True, slots=True)
class VehicleTruth:
    """Ground truth of one vehicle (fields as SimVehicleTruth, plus road/map coordinates)."""

    vehicle_id: str
    uid: int
    kind: int
    time_s: float
    latitude_deg: float
    longitude_deg: float
    altitude_m: float
    heading_deg: float
    speed_mps: float
    accel_mps2: float
    yaw_rate_rps: float
    lane_index: int  # as the platform counts: 0 = rightmost lane present here
    road_lane: int  # the road's own lane number (carma.sim.roads.Lane.index)
    length_m: float
    width_m: float
    brake_pedal: float
    throttle_pedal: float
    acc_switch_on: bool
    driver_override: bool
    actuators_enabled: bool
    s_m: float
    d_m: float
    east_m: float
    north_m: float
    yaw_rad: float
    crashed: bool


@dataclass(frozen=True, slots=True)
class ObjectTruth:
    """Another road user in the host body frame (x forward, y left), as SimObject."""

    uid: int
    vehicle_id: str
    x_m: float
    y_m: float
    vx_mps: float
    vy_mps: float
    length_m: float
    width_m: float
    heading_rad: float
    connected: bool


@dataclass(frozen=True, slots=True)
class SignalGroupState:
    intersection_id: int
    group_id: int
    state: int
    time_to_change_s: float
    lanes: tuple[int, ...]
    stop_line_m: float


_FLOAT_FIELDS = ("s", "d", "v", "a", "a_cmd", "rel_yaw", "yaw", "yaw_rate", "length", "width",
                 "accel_max", "decel_max", "jerk", "tau", "v0_abs", "v0_factor", "T", "a_idm",
                 "b_idm", "s0", "delta", "p", "b_safe", "thr", "bias", "lc_dur_mobil",
                 "cooldown", "cooldown_until", "lc_prog", "lc_dur", "distance", "time_in",
                 "brake", "throttle")
_INT_FIELDS = ("uid", "kind", "lane", "lc_from", "lc_to")
_BOOL_FIELDS = ("mobil", "crashed", "robotic")


class _Fleet:
    """Struct-of-arrays of every vehicle in the world."""

    def __init__(self) -> None:
        for name in _FLOAT_FIELDS:
            setattr(self, name, np.zeros(0))
        for name in _INT_FIELDS:
            setattr(self, name, np.zeros(0, dtype=np.int64))
        for name in _BOOL_FIELDS:
            setattr(self, name, np.zeros(0, dtype=bool))
        self.names: list[str] = []

    def __len__(self) -> int:
        return len(self.names)

    def append(self, name: str, values: dict) -> None:
        for f in _FLOAT_FIELDS + _INT_FIELDS + _BOOL_FIELDS:
            arr = getattr(self, f)
            setattr(self, f, np.append(arr, np.asarray([values[f]], dtype=arr.dtype)))
        self.names.append(name)

    def keep(self, mask: np.ndarray) -> None:
        for f in _FLOAT_FIELDS + _INT_FIELDS + _BOOL_FIELDS:
            setattr(self, f, getattr(self, f)[mask])
        self.names = [n for n, k in zip(self.names, mask) if k]


@dataclass
class _Command:
    mode: int = MODE_DISABLED
    speed_mps: float = 0.0
    accel_mps2: float = 0.0
    time_s: float = -math.inf


@dataclass
class _CarmaState:
    """Per-CARMA-vehicle state: operator, human driver, robotic command."""

    driver: HumanDriverParams
    dynamics: VehicleDynamics
    acc_switch_on: bool
    command: _Command = field(default_factory=_Command)
    override_latched: bool = False
    tap_until_s: float = -math.inf
    prompt_action: int = 0
    prompt_due_s: float = math.inf
    prompt_deadline_s: float = math.inf
    takeover_due_s: float = math.inf  # asked to take control: the human's hands and feet arrive then


@dataclass
class _ActiveDisturbance:
    spec: SpeedDisturbance
    v_start: float
    v_return: float
    end_s: float


@dataclass
class _FlowState:
    spec: FlowSpec
    next_arrival_s: float
    pending: int = 0
    factor: float | None = None


class World:
    """The simulated world on one road.  See the module docstring for the step order."""

    def __init__(self, road: Road, streams: RngStreams, config: WorldConfig | None = None,
                 dsrc: DsrcConfig | None = None, cellular: CellularConfig | None = None) -> None:
        self.road = road
        self.config = config or WorldConfig()
        self.streams = streams
        self.radio = RadioChannel(streams, dsrc, cellular)
        self.time_s = 0.0
        self.start_time_s = 0.0
        self.steps = 0
        self.event_log: list[WorldEvent] = []  # every event so far (drain_events: the new ones)
        self._fleet = _Fleet()
        self._next_uid = 1
        self._carma: dict[str, _CarmaState] = {}
        self._events: list[WorldEvent] = []
        self._scheduled: list[tuple[float, int, object]] = []
        self._disturbances: dict[str, _ActiveDisturbance] = {}
        self._cut_ins: list[CutIn] = []
        self._flows: list[_FlowState] = []
        self._infrastructure: dict[str, tuple[float, float]] = {}
        self._contacts: set[tuple[int, int]] = set()
        self.collision_count = 0
        self.departed: dict[str, tuple[float, float]] = {}  # name -> (distance_m, time_s)
        self.traffic_spawned = 0
        self.traffic_left = 0
        self._lane_limit = np.array([ln.speed_limit_mps for ln in road.lanes])
        self._lane_end = np.array([ln.end_m for ln in road.lanes])
        self._lane_start = np.array([ln.start_m for ln in road.lanes])
        self._lane_change_from = np.array([ln.change_from_m for ln in road.lanes])
        self._lane_enter = np.array([ln.enter_allowed for ln in road.lanes])

    # ------------------------------------------------------------------ building
    def add_vehicle(self, spawn: VehicleSpawn) -> int:
        """Place a vehicle; returns its numeric uid.  Raises if the id is taken or the lane
        does not exist at ``s_m``."""
        if spawn.vehicle_id in self._fleet.names or spawn.vehicle_id in self._infrastructure:
            raise SimError(f"vehicle id {spawn.vehicle_id!r} is already in the world")
        lane = self.road.lane(spawn.lane)
        if not lane.start_m <= spawn.s_m <= lane.end_m:
            raise RoadError(f"vehicle {spawn.vehicle_id}: lane {spawn.lane} does not exist "
                                f"at s = {spawn.s_m} m (it spans {lane.start_m}..{lane.end_m} m)")
        dyn, drv = spawn.dynamics, spawn.driver
        idm = drv.idm
        mob = spawn.mobil
        uid = self._next_uid
        self._next_uid += 1
        v0_abs = drv.desired_speed_mps if drv.desired_speed_mps is not None else math.nan
        if spawn.kind == KIND_TRAFFIC and drv.desired_speed_mps is None:
            v0_abs = math.nan
        d = float(self.road.lane_center_offset_m(np.array([spawn.lane]), np.array([spawn.s_m]))[0])
        yaw = float(self.road.heading_yaw_rad(spawn.s_m - dyn.length_m / 2.0))
        self._fleet.append(spawn.vehicle_id, {
            "s": spawn.s_m, "d": d, "v": spawn.speed_mps, "a": 0.0, "a_cmd": 0.0,
            "rel_yaw": 0.0, "yaw": yaw, "yaw_rate": 0.0,
            "length": dyn.length_m, "width": dyn.width_m,
            "accel_max": dyn.max_accel_mps2, "decel_max": dyn.max_decel_mps2,
            "jerk": dyn.jerk_limit_mps3, "tau": dyn.actuator_lag_s,
            "v0_abs": v0_abs, "v0_factor": spawn.desired_speed_factor,
            "T": idm.time_headway_s, "a_idm": idm.max_accel_mps2,
            "b_idm": idm.comfortable_decel_mps2, "s0": idm.min_gap_m, "delta": idm.delta,
            "p": mob.politeness if mob else 0.0, "b_safe": mob.safe_decel_mps2 if mob else 4.0,
            "thr": mob.threshold_mps2 if mob else 0.0,
            "bias": mob.keep_right_bias_mps2 if mob else 0.0,
            "lc_dur_mobil": mob.lane_change_duration_s if mob else drv.lane_change_duration_s,
            "cooldown": mob.cooldown_s if mob else 0.0, "cooldown_until": self.time_s,
            "lc_prog": 0.0, "lc_dur": 1.0, "distance": 0.0, "time_in": 0.0,
            "brake": 0.0, "throttle": 0.0,
            "uid": uid, "kind": spawn.kind, "lane": spawn.lane, "lc_from": spawn.lane,
            "lc_to": -1, "mobil": mob is not None and spawn.kind != KIND_CARMA,
            "crashed": False, "robotic": False,
        })
        if spawn.kind == KIND_CARMA:
            self._carma[spawn.vehicle_id] = _CarmaState(drv, dyn, spawn.acc_switch_on)
        if spawn.kind != KIND_TRAFFIC:  # anonymous traffic is only counted
            self._emit("spawned", (spawn.vehicle_id,), f"lane {spawn.lane} at s={spawn.s_m:.1f} m",
                       {"kind": spawn.kind})
        return uid

    def add_flow(self, flow: FlowSpec) -> None:
        """Add a Poisson entry flow of traffic at the start of ``flow.lane``."""
        self.road.lane(flow.lane)
        rng = self.streams.stream(f"flow/{flow.lane}/{len(self._flows)}")
        first = self.time_s + rng.exponential(3600.0 / flow.rate_vph)
        self._flows.append(_FlowState(flow, first))

    def add_initial_traffic(self, spec: InitialTraffic) -> int:
        """Fill lanes with traffic at the start, keeping clear of vehicles already placed.
        Returns the number of vehicles added."""
        rng = self.streams.stream("initial_traffic")
        lanes = spec.lanes or tuple(range(self.road.lane_count))
        spacing = 1000.0 / spec.vehicles_per_km
        added = 0
        for lane_idx in lanes:
            lane = self.road.lane(lane_idx)
            n = int((lane.end_m - lane.start_m) // spacing)
            jitter = rng.uniform(-0.25, 0.25, size=n) * spacing
            factors = self._draw_factors(rng, n, spec.desired_speed_factor_mean,
                                         spec.desired_speed_factor_std)
            for k in range(n):
                s = lane.start_m + (k + 0.5) * spacing + jitter[k]
                length = spec.dynamics.length_m
                if s - length < lane.start_m or s > lane.end_m - 50.0:
                    continue
                limit = lane.speed_limit_at(s)
                v = self._insertion_speed(lane_idx, s, length,
                                          min(spec.speed_mps, limit * factors[k]), spec.idm)
                if v is None:
                    continue
                self._add_traffic(lane_idx, s, v, spec.dynamics, spec.idm, spec.mobil, factors[k])
                added += 1
        return added

    def add_infrastructure(self, node_id: str, s_m: float, d_m: float) -> None:
        """A fixed radio node (RSU) at road coordinates ``(s_m, d_m)``."""
        if node_id in self._infrastructure or node_id in self._fleet.names:
            raise SimError(f"radio node id {node_id!r} is already in the world")
        e, n, _, _ = self.road.to_enu(s_m, d_m)
        self._infrastructure[node_id] = (float(e), float(n))

    def schedule(self, event: SpeedDisturbance | BrakeTap | AccSwitch | DriverFault | CutIn) -> None:
        """Schedule a scripted event (its vehicle must exist when it fires)."""
        at = event.start_s if isinstance(event, SpeedDisturbance) else event.at_s
        self._scheduled.append((at, len(self._scheduled), event))
        self._scheduled.sort(key=lambda x: (x[0], x[1]))

    def add_radio_degradation(self, degradation: Degradation) -> None:
        self.radio.add_degradation(degradation)
        self._scheduled.append((degradation.start_s, len(self._scheduled), degradation))
        self._scheduled.sort(key=lambda x: (x[0], x[1]))

    # ------------------------------------------------------------------ inputs
    def set_actuator_command(self, vehicle_id: str, mode: int, speed_mps: float = 0.0,
                             accel_mps2: float = 0.0) -> None:
        """The robotic controller's command (SimActuatorCommand), stamped with world time."""
        state = self._carma_state(vehicle_id)
        if mode not in (MODE_DISABLED, MODE_SPEED, MODE_ACCEL):
            raise SimError(f"actuator command for {vehicle_id}: unknown mode {mode}")
        if not (math.isfinite(speed_mps) and math.isfinite(accel_mps2)):
            raise SimError(f"actuator command for {vehicle_id}: non-finite value")
        state.command = _Command(mode, max(0.0, speed_mps), accel_mps2, self.time_s)
        if mode == MODE_DISABLED:
            state.override_latched = False  # the controller acknowledged the override

    def instruct(self, vehicle_id: str, action: int) -> None:
        """A UI instruction to the human driver (UiInstruction.action)."""
        state = self._carma_state(vehicle_id)
        if action in (ACTION_LANE_CHANGE_LEFT, ACTION_LANE_CHANGE_RIGHT):
            f = self._fleet
            if vehicle_id in f.names and f.lc_to[f.names.index(vehicle_id)] >= 0:
                return  # already changing lanes: a repeated prompt is the same instruction
            if state.prompt_action == action:
                return  # already about to act on it
            rng = self.streams.stream(f"driver/{vehicle_id}")
            delay = state.driver.reaction_time_s + rng.random() * state.driver.reaction_jitter_s
            state.prompt_action = action
            state.prompt_due_s = self.time_s + delay
            state.prompt_deadline_s = self.time_s + delay + state.driver.prompt_timeout_s
        elif action == ACTION_TAKE_CONTROL:
            # A human needs time to take over (the robotic controller keeps driving until then);
            # a repeated request does not delay one already coming.
            due = self.time_s + state.driver.takeover_reaction_s
            state.takeover_due_s = min(state.takeover_due_s, due)
        elif action == ACTION_NONE:
            state.prompt_action = 0  # "keep lane": forget a prompt not yet acted on

    def transmit(self, frame: Frame, now_s: float | None = None) -> list[Delivery]:
        """A radio frame sent at ``now_s`` (default: world time) from where the nodes are
        now; returns the receptions scheduled (collect them with ``radio.due``)."""
        t = self.time_s if now_s is None else now_s
        return self.radio.transmit(frame, t, self.radio_positions())

    # ------------------------------------------------------------------ outputs
    @property
    def vehicle_ids(self) -> list[str]:
        return list(self._fleet.names)

    @property
    def carma_ids(self) -> list[str]:
        return [n for n in self._fleet.names if n in self._carma]

    def start_at(self, t_s: float) -> None:
        """Set the world's clock before the first step (to the context clock's start)."""
        if self.steps:
            raise SimError("the world clock can be set only before the first step")
        self.time_s = self.start_time_s = float(t_s)

    def drain_events(self) -> list[WorldEvent]:
        out, self._events = self._events, []
        return out

    def radio_positions(self) -> dict[str, tuple[float, float]]:
        """(east_m, north_m) of every radio node: CARMA vehicles and infrastructure."""
        f = self._fleet
        out = dict(self._infrastructure)
        idx = [i for i, n in enumerate(f.names) if n in self._carma]
        if idx:
            e, n, _, _ = self.road.to_enu(f.s[idx] - f.length[idx] / 2.0, f.d[idx])
            for k, i in enumerate(idx):
                out[f.names[i]] = (float(e[k]), float(n[k]))
        return out

    def truth(self, vehicle_ids: list[str] | None = None) -> list[VehicleTruth]:
        """Ground truth of the named vehicles (default: all), geodetic conversion vectorised."""
        f = self._fleet
        if vehicle_ids is None:
            idx = np.arange(len(f))
        else:
            idx = np.array([self._index(v) for v in vehicle_ids], dtype=int)
        if len(idx) == 0:
            return []
        sc = f.s[idx] - f.length[idx] / 2.0
        e, n, _, _ = self.road.to_enu(sc, f.d[idx])
        lat, lon, alt = self.road.to_geodetic(sc, f.d[idx])
        lat, lon, alt = np.atleast_1d(lat), np.atleast_1d(lon), np.atleast_1d(alt)
        rank = np.atleast_1d(self.road.lane_rank(f.lane[idx], sc))
        heading = (90.0 - np.degrees(f.yaw[idx])) % 360.0
        cols = [a.tolist() for a in (
            lat, lon, alt, heading, f.v[idx], f.a[idx], f.yaw_rate[idx], rank, f.lane[idx],
            f.length[idx], f.width[idx], f.brake[idx], f.throttle[idx], f.robotic[idx],
            f.s[idx], f.d[idx], np.atleast_1d(e), np.atleast_1d(n), f.yaw[idx], f.crashed[idx],
            f.uid[idx], f.kind[idx])]
        out = []
        for i, row in zip(idx.tolist(), zip(*cols)):
            name = f.names[i]
            st = self._carma.get(name)
            (la, lo, al, hd, v, a, yr, rk, ln, le, wi, br, th, rob, s, d, ee, nn, yw, cr, uid,
             kind) = row
            out.append(VehicleTruth(
                name, uid, kind, self.time_s, la, lo, al, hd, v, a, yr, rk, ln, le, wi, br, th,
                bool(st.acc_switch_on) if st else False,
                bool(st and self.time_s < st.tap_until_s), rob, s, d, ee, nn, yw, cr))
        return out

    def surroundings(self, vehicle_id: str) -> list[ObjectTruth]:
        """Every other road user within the surroundings range, in the host body frame."""
        f = self._fleet
        h = self._index(vehicle_id)
        e, n, _, _ = self.road.to_enu(f.s - f.length / 2.0, f.d)
        de, dn = e - e[h], n - n[h]
        near = np.hypot(de, dn) <= self.config.surroundings_range_m
        near[h] = False
        idx = np.nonzero(near)[0]
        c, s = math.cos(f.yaw[h]), math.sin(f.yaw[h])
        ve, vn = f.v * np.cos(f.yaw), f.v * np.sin(f.yaw)
        rve, rvn = ve[idx] - ve[h], vn[idx] - vn[h]
        x = c * de[idx] + s * dn[idx]
        y = -s * de[idx] + c * dn[idx]
        vx = c * rve + s * rvn
        vy = -s * rve + c * rvn
        rel = (f.yaw[idx] - f.yaw[h] + math.pi) % (2 * math.pi) - math.pi
        return [ObjectTruth(int(f.uid[i]), f.names[i], float(x[k]), float(y[k]), float(vx[k]),
                            float(vy[k]), float(f.length[i]), float(f.width[i]), float(rel[k]),
                            f.names[i] in self._carma)
                for k, i in enumerate(idx)]

    def signal_states(self) -> list[SignalGroupState]:
        out = []
        for plan in self.road.signals:
            groups = {g.group_id: g for g in plan.groups}
            for gid, state, ttc in plan.states_at(self.time_s):
                g = groups[gid]
                out.append(SignalGroupState(plan.intersection_id, gid, state, ttc, g.lanes,
                                            g.stop_line_m))
        return out

    def distances(self) -> dict[str, tuple[float, float]]:
        """(distance_m, time_in_world_s) of every named (non-traffic) vehicle, present or gone."""
        f = self._fleet
        out = dict(self.departed)
        for i, name in enumerate(f.names):
            if f.kind[i] != KIND_TRAFFIC:
                out[name] = (float(f.distance[i]), float(f.time_in[i]))
        return out

    def traffic_mean_speed_mps(self) -> float:
        f = self._fleet
        mask = f.kind == KIND_TRAFFIC
        return float(np.mean(f.v[mask])) if np.any(mask) else 0.0

    # ------------------------------------------------------------------ the step
    def step(self, dt: float | None = None) -> None:
        """Advance the world by one fixed step (``dt`` defaults to ``config.step_s``)."""
        dt = self.config.step_s if dt is None else dt
        if not dt > 0.0:
            raise SimError(f"world step dt must be positive, got {dt}")
        self._fire_scheduled()
        self._run_takeovers()
        self._run_flows()
        f = self._fleet
        if len(f):
            index = LaneIndex(f.s, f.lane, self._second_lane())
            acc = self._accelerations(index)
            self._run_cut_ins()
            self._lane_change_decisions(index, acc)
            self._integrate(acc, dt)
            self._remove_departed()
            self._check_collisions()
        self.time_s = round(self.time_s + dt, 9)
        self.steps += 1

    # ------------------------------------------------------------------ internals
    def _emit(self, kind: str, ids: tuple[str, ...], detail: str = "", data: dict | None = None):
        self._record(WorldEvent(self.time_s, kind, ids, detail, data or {}))

    def _record(self, event: WorldEvent) -> None:
        self._events.append(event)
        self.event_log.append(event)

    def _index(self, vehicle_id: str) -> int:
        try:
            return self._fleet.names.index(vehicle_id)
        except ValueError:
            raise UnknownVehicleError(f"no vehicle {vehicle_id!r} in the world") from None

    def _carma_state(self, vehicle_id: str) -> _CarmaState:
        state = self._carma.get(vehicle_id)
        if state is None or vehicle_id not in self._fleet.names:
            raise UnknownVehicleError(f"no CARMA vehicle {vehicle_id!r} in the world")
        return state

    def _second_lane(self) -> np.ndarray:
        f = self._fleet
        changing = f.lc_to >= 0
        other = np.where(f.lane == f.lc_from, f.lc_to, f.lc_from)
        return np.where(changing, other, -1)

    @staticmethod
    def _draw_factors(rng: np.random.Generator, n: int, mean: float, std: float) -> np.ndarray:
        return np.clip(rng.normal(mean, std, size=n), 0.6, 1.4) if std > 0 else np.full(n, mean)

    def _insertion_speed(self, lane: int, s: float, length: float, speed: float,
                         idm) -> float | None:
        """The highest speed (at most ``speed``, in 0.5 m/s steps) at which a vehicle can be
        inserted with its front at ``s`` in ``lane`` so that neither it nor its new follower
        needs more than comfortable IDM braking; None when there is no room at all."""
        f = self._fleet
        candidates = np.concatenate([np.arange(speed, 0.0, -0.5), [0.0]])
        ok = np.ones(len(candidates), dtype=bool)
        if len(f):
            occ = (f.lane == lane) | (self._second_lane() == lane)
            ahead = occ & (f.s >= s)
            behind = occ & (f.s < s)
            if np.any(ahead):
                k = np.nonzero(ahead)[0][np.argmin(f.s[ahead])]
                gap = f.s[k] - f.length[k] - s
                if gap < idm.min_gap_m + 0.5:
                    return None
                a = idm_accel(candidates, max(speed, 0.1), gap, f.v[k], idm.time_headway_s,
                              idm.max_accel_mps2, idm.comfortable_decel_mps2, idm.min_gap_m,
                              idm.delta)
                ok &= a >= -idm.comfortable_decel_mps2
            if np.any(behind):
                k = np.nonzero(behind)[0][np.argmax(f.s[behind])]
                gap = s - length - f.s[k]
                if gap < f.s0[k] + 0.5:
                    return None
                a = idm_accel(np.full(len(candidates), f.v[k]), 30.0, gap, candidates, f.T[k],
                              f.a_idm[k], f.b_idm[k], f.s0[k], f.delta[k])
                ok &= a >= -f.b_idm[k]
        if not np.any(ok):
            return None
        return float(candidates[np.argmax(ok)])

    def _add_traffic(self, lane: int, s: float, speed: float, dyn: VehicleDynamics, idm,
                     mobil, factor: float) -> None:
        name = f"traffic_{self._next_uid}"
        spawn = VehicleSpawn(name, KIND_TRAFFIC, lane, s, speed, dyn,
                             HumanDriverParams(idm=idm), mobil, float(factor))
        self.add_vehicle(spawn)
        self.traffic_spawned += 1

    def _run_flows(self) -> None:
        for k, fs in enumerate(self._flows):
            rng = self.streams.stream(f"flow/{fs.spec.lane}/{k}")
            while fs.next_arrival_s <= self.time_s:
                fs.pending += 1
                fs.next_arrival_s += rng.exponential(3600.0 / fs.spec.rate_vph)
            if fs.pending == 0:
                continue
            spec = fs.spec
            lane = self.road.lane(spec.lane)
            s = lane.start_m + spec.dynamics.length_m
            if fs.factor is None:  # drawn once per vehicle, before it finds room
                fs.factor = float(self._draw_factors(rng, 1, spec.desired_speed_factor_mean,
                                                     spec.desired_speed_factor_std)[0])
            speed = min(spec.entry_speed_mps, fs.factor * lane.speed_limit_at(s))
            v = self._insertion_speed(spec.lane, s, spec.dynamics.length_m, speed, spec.idm)
            if v is not None:
                self._add_traffic(spec.lane, s, v, spec.dynamics, spec.idm, spec.mobil, fs.factor)
                fs.pending -= 1
                fs.factor = None

    def _fire_scheduled(self) -> None:
        while self._scheduled and self._scheduled[0][0] <= self.time_s + 1e-9:
            _, _, ev = self._scheduled.pop(0)
            if isinstance(ev, SpeedDisturbance):
                i = self._index(ev.vehicle_id)
                f = self._fleet
                v_ret = ev.return_speed_mps if ev.return_speed_mps is not None else (
                    self._desired_speed(np.array([i]))[0])
                v_start = float(f.v[i])
                self._disturbances[ev.vehicle_id] = _ActiveDisturbance(
                    ev, v_start, float(v_ret), ev.end_time_s(v_start, float(v_ret)))
                self._emit("speed_disturbance", (ev.vehicle_id,),
                           f"to {ev.target_speed_mps:.2f} m/s, hold {ev.hold_s:.1f} s")
            elif isinstance(ev, BrakeTap):
                self._carma_state(ev.vehicle_id)
                self._brake_tap(ev.vehicle_id, "scripted brake tap")
            elif isinstance(ev, AccSwitch):
                self._carma_state(ev.vehicle_id).acc_switch_on = ev.on
                self._emit("acc_switch", (ev.vehicle_id,), "on" if ev.on else "off")
            elif isinstance(ev, CutIn):
                self._index(ev.vehicle_id)
                self._index(ev.cutter_id)
                self._cut_ins.append(ev)
            elif isinstance(ev, DriverFault):
                self._index(ev.vehicle_id)
                self._emit("driver_fault", (ev.vehicle_id,), f"{ev.device} {ev.kind}",
                           {"device": ev.device, "fault": ev.kind, "duration_s": ev.duration_s})
            elif isinstance(ev, Degradation):
                self._emit("radio_degradation", tuple(sorted(ev.nodes)),
                           f"{ev.channel}: extra loss {ev.extra_loss:.2f}, range x"
                           f"{ev.range_scale:.2f}, +{ev.extra_latency_s:.3f} s until {ev.end_s:.1f} s")

    def _run_cut_ins(self) -> None:
        """Start each armed cut-in whose vehicle is now close enough ahead of its target."""
        f = self._fleet
        for ev in list(self._cut_ins):
            if ev.cutter_id not in f.names or ev.vehicle_id not in f.names or self.time_s > ev.at_s + ev.give_up_s:
                self._cut_ins.remove(ev)
                continue
            k, h = f.names.index(ev.cutter_id), f.names.index(ev.vehicle_id)
            if f.lc_to[k] >= 0 or abs(int(f.lane[k]) - int(f.lane[h])) != 1:
                continue
            gap = float(f.s[k] - f.length[k] - f.s[h])
            if 0.0 < gap <= ev.time_gap_s * max(float(f.v[h]), 0.1):
                self._cut_ins.remove(ev)
                self._start_lane_change(k, int(f.lane[h]), ev.duration_s)

    def _run_takeovers(self) -> None:
        for name, st in self._carma.items():
            if st.takeover_due_s <= self.time_s + 1e-9:
                st.takeover_due_s = math.inf
                self._brake_tap(name, "operator asked to take control")

    def _brake_tap(self, vehicle_id: str, reason: str) -> None:
        st = self._carma[vehicle_id]
        st.tap_until_s = self.time_s + st.driver.brake_tap_duration_s
        was_engaged = bool(self._fleet.robotic[self._index(vehicle_id)])
        st.override_latched = True
        self._emit("driver_override", (vehicle_id,), reason, {"was_engaged": was_engaged})

    def _desired_speed(self, idx: np.ndarray) -> np.ndarray:
        f = self._fleet
        lane = f.lane[idx]
        limit = self._lane_limit[lane]
        for ln in self.road.lanes:
            if ln.ramp_speed_limit_mps is not None:
                limit = np.where((lane == ln.index) & (f.s[idx] < ln.taper_end_m),
                                 ln.ramp_speed_limit_mps, limit)
        return np.where(np.isnan(f.v0_abs[idx]), f.v0_factor[idx] * limit, f.v0_abs[idx])

    def _pair_accel(self, i: np.ndarray, leader: np.ndarray, gap: np.ndarray | None = None,
                    v_leader: np.ndarray | None = None, v0: np.ndarray | None = None) -> np.ndarray:
        """IDM acceleration of vehicles ``i`` behind ``leader`` (NO_VEHICLE = free road)."""
        f = self._fleet
        has = leader != NO_VEHICLE
        ld = np.where(has, leader, 0)
        if gap is None:
            gap = np.where(has, f.s[ld] - f.length[ld] - f.s[i], FREE_GAP_M)
        if v_leader is None:
            v_leader = np.where(has, f.v[ld], 0.0)
        if v0 is None:
            v0 = self._desired_speed(i)
        return idm_accel(f.v[i], v0, gap, v_leader, f.T[i], f.a_idm[i], f.b_idm[i], f.s0[i],
                         f.delta[i])

    def _obstacle_accel(self, i: np.ndarray, lane: np.ndarray, v0: np.ndarray) -> np.ndarray:
        """IDM acceleration towards the nearest fixed obstacle in ``lane`` (lane end, stop
        line at red or yellow); +inf where there is none."""
        f = self._fleet
        out = np.full(len(i), np.inf)
        s = f.s[i]
        end = self._lane_end[lane]
        hard_end = end < self.road.length_m - 1e-6
        gap = np.where(hard_end & (s <= end), end - s, FREE_GAP_M)
        for g in self.signal_states():
            if g.state not in (SIGNAL_RED, SIGNAL_YELLOW) or not g.lanes:
                continue
            to_line = g.stop_line_m - s
            ctl = np.isin(lane, g.lanes) & (to_line > 0.0) & (to_line < _SIGNAL_SIGHT_M)
            if g.state == SIGNAL_YELLOW:
                needed = f.v[i] ** 2 / (2.0 * np.maximum(to_line, 0.01))
                ctl &= needed <= _YELLOW_STOP_DECEL_MPS2
            gap = np.where(ctl, np.minimum(gap, to_line), gap)
        obstacle = gap < FREE_GAP_M
        if np.any(obstacle):
            a = idm_accel(f.v[i], v0, gap, 0.0, f.T[i], f.a_idm[i], f.b_idm[i], f.s0[i], f.delta[i])
            out = np.where(obstacle, a, out)
        return out

    def _accelerations(self, index: LaneIndex) -> np.ndarray:
        """Commanded acceleration of every vehicle this step (before the plant)."""
        f = self._fleet
        n = len(f)
        i = np.arange(n)
        v0 = self._desired_speed(i)
        leaders = index.leaders()
        self._leaders = leaders
        acc = self._pair_accel(i, leaders[0], v0=v0)
        acc = np.minimum(acc, np.where(leaders[1] != NO_VEHICLE,
                                       self._pair_accel(i, leaders[1], v0=v0), np.inf))
        acc = np.minimum(acc, self._obstacle_accel(i, f.lane, v0))
        # scripted speed disturbances (human-driven only): track the profile, never closer
        # than car following allows
        for name in list(self._disturbances):
            dist = self._disturbances[name]
            if name not in f.names or self.time_s >= dist.end_s:
                del self._disturbances[name]
                continue
            k = f.names.index(name)
            v_ref, dv_ref = dist.spec.reference_speed(self.time_s, dist.v_start, dist.v_return)
            track = dv_ref + 2.0 * (v_ref - f.v[k])
            follow = min(float(self._pair_accel(np.array([k]), leaders[row, k:k + 1],
                                                v0=np.array([1e3]))[0]) for row in (0, 1))
            acc[k] = min(track, follow, self._obstacle_accel(np.array([k]), f.lane[[k]],
                                                             np.array([1e3]))[0])
        self._human_acc = acc.copy()
        # CARMA vehicles: robotic command or the human
        f.robotic[:] = False
        f.brake[:] = np.clip(-acc / f.decel_max, 0.0, 1.0)
        f.throttle[:] = np.clip(acc / f.accel_max, 0.0, 1.0)
        for name, st in self._carma.items():
            if name not in f.names:
                continue
            k = f.names.index(name)
            cmd = st.command
            fresh = self.time_s - cmd.time_s <= st.dynamics.command_timeout_s + 1e-9
            engaged = (st.acc_switch_on and not st.override_latched and fresh
                       and cmd.mode != MODE_DISABLED and not f.crashed[k])
            if engaged and st.driver.override_ttc_s is not None:
                ld = leaders[0, k]
                if ld != NO_VEHICLE:
                    closing = f.v[k] - f.v[ld]
                    gap = f.s[ld] - f.length[ld] - f.s[k]
                    if closing > 0.0 and gap / closing < st.driver.override_ttc_s:
                        self._brake_tap(name, f"time-to-collision {gap / closing:.2f} s")
                        engaged = False
            tapping = self.time_s < st.tap_until_s
            if engaged:
                f.robotic[k] = True
                if cmd.mode == MODE_SPEED:
                    lim_up = min(cmd.accel_mps2, f.accel_max[k]) if cmd.accel_mps2 > 0 else f.accel_max[k]
                    lim_dn = min(cmd.accel_mps2, f.decel_max[k]) if cmd.accel_mps2 > 0 else f.decel_max[k]
                    acc[k] = float(np.clip(st.dynamics.speed_gain_per_s * (cmd.speed_mps - f.v[k]),
                                           -lim_dn, lim_up))
                else:
                    acc[k] = cmd.accel_mps2
                f.brake[k] = 0.0
                f.throttle[k] = 0.0
            elif tapping:
                acc[k] = min(acc[k], -st.driver.brake_tap_decel_mps2)
                f.brake[k] = max(f.brake[k], 0.3)
                f.throttle[k] = 0.0
        return np.clip(acc, -f.decel_max, f.accel_max)

    def _lane_change_decisions(self, index: LaneIndex, acc: np.ndarray) -> None:
        f = self._fleet
        n = len(f)
        idle = (f.lc_to < 0) & ~f.crashed
        cand = np.nonzero(idle & f.mobil & (self.time_s >= f.cooldown_until))[0]
        best_gain = np.full(n, -np.inf)
        best_lane = np.full(n, -1)
        if len(cand):
            own_lane_ends = self._lane_end[f.lane[cand]] < self.road.length_m - 1e-6
            for direction in (+1, -1):
                target = f.lane[cand] + direction
                ok, a_c_new, a_n_new, foll_new, gap_f = self._target_lane_check(index, cand, target)
                if not np.any(ok):
                    continue
                a_c = self._human_acc[cand]
                a_n = np.where(foll_new != NO_VEHICLE, self._human_acc[np.maximum(foll_new, 0)], 0.0)
                _, old_f = index.neighbours(f.lane[cand], f.s[cand] - 1e-6)
                lead_i = self._leaders[0, cand]
                has_o = old_f != NO_VEHICLE
                o = np.maximum(old_f, 0)
                gap_o = np.where(lead_i != NO_VEHICLE,
                                 f.s[np.maximum(lead_i, 0)] - f.length[np.maximum(lead_i, 0)] - f.s[o],
                                 FREE_GAP_M)
                v_lo = np.where(lead_i != NO_VEHICLE, f.v[np.maximum(lead_i, 0)], 0.0)
                a_o_new = np.where(has_o, self._pair_accel(o, lead_i, gap=gap_o, v_leader=v_lo), 0.0)
                a_o = np.where(has_o, self._human_acc[o], 0.0)
                p = f.p[cand]
                gain = (a_c_new - a_c) + p * ((a_n_new - a_n) + (a_o_new - a_o)) - f.thr[cand]
                gain += f.bias[cand] * (-direction)  # keep right
                gain += np.where(own_lane_ends & (f.s[cand] >= self._lane_change_from[f.lane[cand]]),
                                 _MERGE_URGENCY_MPS2, 0.0)
                gain = np.where(ok, gain, -np.inf)
                better = gain > np.maximum(best_gain[cand], 0.0)
                best_gain[cand] = np.where(better, gain, best_gain[cand])
                best_lane[cand] = np.where(better, target, best_lane[cand])
        # resolve conflicts: of two vehicles moving into the same lane at once near each
        # other (from both sides, or one just behind the other), only the larger gain goes
        chosen = np.nonzero(best_lane >= 0)[0]
        accepted: list[int] = []
        for k in chosen[np.argsort(-best_gain[chosen], kind="stable")]:
            clash = False
            for j in accepted:
                if best_lane[j] == best_lane[k]:
                    reach = max(f.length[j], f.length[k]) + f.s0[k] + f.T[k] * max(f.v[j], f.v[k])
                    clash = abs(f.s[j] - f.s[k]) < reach
                    if clash:
                        break
            if not clash:
                accepted.append(int(k))
        for k in accepted:
            self._start_lane_change(k, int(best_lane[k]), float(f.lc_dur_mobil[k]))
        # prompted humans of CARMA vehicles; without the robotic controller engaged, the
        # human also leaves a lane that ends on their own
        for name, st in self._carma.items():
            if name not in f.names:
                continue
            k = f.names.index(name)
            lane_k = int(f.lane[k])
            if (st.prompt_action == 0 and not f.robotic[k] and f.lc_to[k] < 0
                    and self._lane_end[lane_k] < self.road.length_m - 1e-6
                    and f.s[k] >= self._lane_change_from[lane_k]):
                st.prompt_action = ACTION_LANE_CHANGE_LEFT
                st.prompt_due_s = self.time_s
                st.prompt_deadline_s = math.inf
            if st.prompt_action == 0 or self.time_s < st.prompt_due_s:
                continue
            if f.lc_to[k] >= 0:
                continue
            direction = +1 if st.prompt_action == ACTION_LANE_CHANGE_LEFT else -1
            target = np.array([f.lane[k] + direction])
            ok, a_c_new, a_n_new, _, _ = self._target_lane_check(
                index, np.array([k]), target, safe_decel=st.driver.safe_decel_mps2)
            if not ok[0] and f.v[k] <= st.driver.low_speed_merge_mps:
                ok = self._low_speed_gap_ok(index, k, int(target[0]), st.driver)
            if ok[0]:
                st.prompt_action = 0
                self._start_lane_change(k, int(target[0]), st.driver.lane_change_duration_s)
            elif self.time_s >= st.prompt_deadline_s:
                st.prompt_action = 0
                self._emit("lane_change_abandoned", (name,), "target lane never free enough")

    def _target_lane_check(self, index: LaneIndex, cand: np.ndarray, target: np.ndarray,
                           safe_decel: float | None = None):
        """Whether ``cand`` may move into ``target`` now (lane exists and is enterable, the
        change is allowed here, gaps safe); also its own and the new follower's new accel."""
        f = self._fleet
        nl = self.road.lane_count
        valid = (target >= 0) & (target < nl)
        t = np.clip(target, 0, nl - 1)
        s = f.s[cand]
        valid &= (self._lane_start[t] <= s - f.length[cand]) & (s < self._lane_end[t] - 5.0)
        valid &= self._lane_enter[t]
        valid &= s >= self._lane_change_from[f.lane[cand]]
        lead, foll = index.neighbours(t, s)
        has_l, has_f = lead != NO_VEHICLE, foll != NO_VEHICLE
        ld, fl = np.maximum(lead, 0), np.maximum(foll, 0)
        gap_l = np.where(has_l, f.s[ld] - f.length[ld] - s, FREE_GAP_M)
        gap_f = np.where(has_f, s - f.length[cand] - f.s[fl], FREE_GAP_M)
        v0 = self._desired_speed(cand)
        a_c_new = self._pair_accel(cand, lead, gap=gap_l)
        a_c_new = np.minimum(a_c_new, self._obstacle_accel(cand, t, v0))
        a_n_new = np.where(has_f, self._pair_accel(fl, np.where(has_f, cand, NO_VEHICLE),
                                                   gap=gap_f, v_leader=f.v[cand]), 0.0)
        b_safe = f.b_safe[cand] if safe_decel is None else np.full(len(cand), safe_decel)
        safe = (gap_l > 0.0) & (gap_f > 0.0) & (a_n_new >= -b_safe) & (a_c_new >= -b_safe)
        return valid & safe, a_c_new, a_n_new, foll, gap_f

    def _low_speed_gap_ok(self, index: LaneIndex, k: int, target: int,
                          driver: HumanDriverParams) -> np.ndarray:
        """A human's gap acceptance from low speed (see :class:`HumanDriverParams`): the
        lane-change rules of :meth:`_target_lane_check` with a kinematic follower check.

        The new follower at ``v_f``, ``g`` behind, keeps its speed for its reaction time
        ``t_r`` and then brakes at ``b``; the host speeds up from ``v_h`` at its IDM
        acceleration ``a_h``.  The gap shrinks least-safely when the speeds meet:
        ``g - s0 - (v_f - v_h) t_r - (v_f - v_h)^2 / (2 (b + a_h)) >= 0`` (with the host's
        speed-up during ``t_r`` neglected, on the safe side) gives ``b_req``; accepted
        when ``b_req <= safe_decel_mps2``."""
        f = self._fleet
        cand, tgt = np.array([k]), np.array([target])
        ok, a_c_new, _, foll, gap_f = self._target_lane_check(index, cand, tgt, safe_decel=math.inf)
        ok &= a_c_new >= -driver.safe_decel_mps2  # the new leader as MOBIL judges it
        if not ok[0] or foll[0] == NO_VEHICLE:
            return ok
        j = int(foll[0])
        dv = float(f.v[j] - f.v[k])
        room = float(gap_f[0]) - float(f.s0[j]) - max(dv, 0.0) * driver.merge_follower_reaction_s
        if dv <= 0.0:
            return np.array([room >= 0.0])
        if room <= 0.0:
            return np.array([False])
        b_req = dv * dv / (2.0 * room) - float(f.a_idm[k])
        return np.array([b_req <= driver.safe_decel_mps2])

    def _start_lane_change(self, k: int, target: int, duration_s: float) -> None:
        f = self._fleet
        f.lc_from[k] = f.lane[k]
        f.lc_to[k] = target
        f.lc_prog[k] = 0.0
        f.lc_dur[k] = duration_s
        f.cooldown_until[k] = self.time_s + duration_s + f.cooldown[k]
        if f.kind[k] != KIND_TRAFFIC:
            self._emit("lane_change_started", (f.names[k],), f"lane {f.lane[k]} -> {target}")

    def _integrate(self, acc_cmd: np.ndarray, dt: float) -> None:
        f = self._fleet
        moving = ~f.crashed
        tau = np.maximum(f.tau, 1e-9)
        decay = np.where(f.tau > 0.0, np.exp(-dt / tau), 0.0)
        lagged = acc_cmd + (f.a - acc_cmd) * decay  # exact first-order response
        a_new = f.a + np.clip(lagged - f.a, -f.jerk * dt, f.jerk * dt)
        # mean acceleration over the step: exact for the first-order response, trapezoid
        # where the jerk limit cut in
        a_mean = np.where(f.tau > 0.0, acc_cmd + (f.a - acc_cmd) * (tau / dt) * (1.0 - decay),
                          acc_cmd)
        a_mean = np.where(a_new != lagged, 0.5 * (f.a + a_new), a_mean)
        v_new = f.v + a_mean * dt
        ds = 0.5 * (f.v + v_new) * dt
        stop = v_new < 0.0
        if np.any(stop):
            # came to rest inside the step: travel to the stopping point and hold
            ds = np.where(stop, np.where(a_mean < 0, f.v ** 2 / (-2.0 * np.minimum(a_mean, -1e-9)),
                                         0.0), ds)
            v_new = np.where(stop, 0.0, v_new)
            a_new = np.where(stop, 0.0, a_new)
        at_rest = (v_new == 0.0) & (a_new < 0.0)
        a_new = np.where(at_rest, 0.0, a_new)
        ds = np.where(moving, ds, 0.0)
        v_new = np.where(moving, v_new, 0.0)
        a_new = np.where(moving, a_new, 0.0)
        s_new = f.s + ds
        # lateral: lane changes progress in time; lanes follow the road (ramp tapers)
        changing = f.lc_to >= 0
        prog = np.where(changing & moving, f.lc_prog + dt / np.maximum(f.lc_dur, 1e-6), f.lc_prog)
        done = changing & (prog >= 1.0)
        w = np.clip(prog, 0.0, 1.0)
        w = w * w * (3.0 - 2.0 * w)
        d_from = self.road.lane_center_offset_m(f.lc_from, s_new)
        d_to = self.road.lane_center_offset_m(np.where(changing, f.lc_to, f.lc_from), s_new)
        d_new = np.where(changing, d_from * (1.0 - w) + d_to * w, d_from)
        lane_new = np.where(changing & (prog >= 0.5), f.lc_to, f.lc_from)
        lateral = d_new - f.d
        rel_yaw = np.where(ds > 1e-3, np.arctan2(lateral, np.maximum(ds, 1e-9)), f.rel_yaw)
        yaw = self.road.heading_yaw_rad(s_new - f.length / 2.0) + rel_yaw
        f.yaw_rate = ((yaw - f.yaw + math.pi) % (2 * math.pi) - math.pi) / dt
        f.yaw, f.rel_yaw = yaw, rel_yaw
        f.s, f.d, f.v, f.a, f.a_cmd = s_new, d_new, v_new, a_new, acc_cmd
        f.distance = f.distance + ds
        f.time_in = f.time_in + dt
        f.lane = lane_new
        f.lc_prog = np.where(done, 0.0, prog)
        for k in np.nonzero(done & (f.kind != KIND_TRAFFIC))[0]:
            self._record(WorldEvent(self.time_s + dt, "lane_change_completed",
                                           (f.names[k],), f"now in lane {f.lc_to[k]}"))
        f.lc_from = np.where(done, f.lc_to, f.lc_from)
        f.lc_to = np.where(done, -1, f.lc_to)

    def _remove_departed(self) -> None:
        f = self._fleet
        gone = (f.s >= self.road.length_m) & ~f.crashed
        if not np.any(gone):
            return
        for k in np.nonzero(gone)[0]:
            name = f.names[k]
            if f.kind[k] == KIND_TRAFFIC:
                self.traffic_left += 1
            else:
                self.departed[name] = (float(f.distance[k]), float(f.time_in[k]))
                self._emit("left", (name,), "reached the end of the road")
            self._carma.pop(name, None)
            self._disturbances.pop(name, None)
        f.keep(~gone)

    def _check_collisions(self) -> None:
        f = self._fleet
        e, n, _, _ = self.road.to_enu(f.s - f.length / 2.0, f.d)
        pairs = overlapping_pairs(np.column_stack([e, n]), f.yaw, f.length, f.width)
        now = {(int(f.uid[i]), int(f.uid[j])) for i, j in pairs}
        for i, j in pairs:
            key = (int(f.uid[i]), int(f.uid[j]))
            if key in self._contacts:
                continue
            self.collision_count += 1
            rel = abs(float(f.v[i] - f.v[j]))
            self._record(WorldEvent(
                self.time_s + self.config.step_s, "collision", (f.names[i], f.names[j]),
                f"relative speed {rel:.2f} m/s", {"relative_speed_mps": rel}))
            if self.config.collision_policy == "stop":
                for k in (i, j):
                    f.crashed[k] = True
                    f.v[k] = 0.0
                    f.a[k] = 0.0
        self._contacts = now
