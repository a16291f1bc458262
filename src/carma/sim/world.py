"""The simulated world: vehicles on a road, signals, radio, collisions; fixed step.

:class:`World` is plain Python with no runtime dependency: ``World.step(dt)`` advances
everything by one fixed step.  It owns the scheduling (scripted events, entry flows,
cut-ins), the radio channel and the events; the vehicles live in one typed struct of
arrays (:class:`carma.sim.fleet.Fleet`), the step's physics and traffic models are pure
functions in :mod:`carma.sim.phases`, and the simulated humans of CARMA vehicles with
their robotic commands are :class:`carma.sim.human.HumanDrivers`, and the signal heads
with the red-light check are :class:`carma.sim.signals.SignalHeads`.

Step order: scripted events -> take-overs -> entry flows -> leaders and accelerations
(IDM, obstacles, disturbances of human-driven vehicles, robotic commands) -> cut-ins -> lane-change decisions
(MOBIL, prompted humans) -> plant integration (lag, limits) and lateral motion ->
vehicles leaving -> collisions.

Position convention: ``s`` is the front bumper along the road; truth positions
(lat/lon, ENU) are the footprint centre.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from carma.sim import phases
from carma.sim.errors import RoadError, SimError, UnknownVehicleError
from carma.sim.events import (
    AccSwitch,
    BrakeTap,
    CutIn,
    DriverFault,
    SpeedDisturbance,
    WorldEvent,
)
from carma.sim.fleet import Fleet
from carma.sim.human import (
    ACTION_LANE_CHANGE_LEFT,
    ACTION_LANE_CHANGE_RIGHT,
    ACTION_NONE,
    ACTION_TAKE_CONTROL,
    MODE_ACCEL,
    MODE_DISABLED,
    MODE_SPEED,
    HumanDrivers,
)
from carma.sim.phases import ActiveDisturbance, LaneTable
from carma.sim.radio import (
    CellularConfig,
    Degradation,
    Delivery,
    DsrcConfig,
    Frame,
    RadioChannel,
)
from carma.sim.rng import RngStreams
from carma.sim.roads import Road
from carma.sim.signals import SignalHeads
from carma.sim.traffic import LaneIndex
from carma.sim.truth import ObjectTruth, SignalGroupState, VehicleTruth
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
    "ACTION_NONE",
    "ACTION_LANE_CHANGE_LEFT",
    "ACTION_LANE_CHANGE_RIGHT",
    "ACTION_TAKE_CONTROL",
]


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


@dataclass
class _FlowState:
    """An entry flow: the next Poisson arrival, vehicles waiting for room, and the desired
    speed factor drawn for the first of them (kept until it enters)."""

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
        self._fleet = Fleet()
        self._lanes = LaneTable.of(road)
        self._humans = HumanDrivers(streams, self._emit)
        self._next_uid = 1
        self._events: list[WorldEvent] = []
        self._scheduled: list[tuple[float, int, object]] = []
        self._disturbances: dict[str, ActiveDisturbance] = {}
        self._cut_ins: list[CutIn] = []
        self._flows: list[_FlowState] = []
        self._infrastructure: dict[str, tuple[float, float]] = {}
        self._contacts: set[tuple[int, int]] = set()
        self.collision_count = 0
        self.departed: dict[str, tuple[float, float]] = {}  # name -> (distance_m, time_s)
        self.traffic_spawned = 0
        self.traffic_left = 0
        # Per-state caches of outputs several callers ask for between two steps (every
        # radio frame wants the radio positions, every CARMA vehicle's surroundings the
        # whole fleet in ENU); cleared whenever the fleet changes.
        self._radio_positions: dict[str, tuple[float, float]] | None = None
        self._fleet_enu: tuple[np.ndarray, ...] | None = None
        self._signals = SignalHeads(road)

    # ------------------------------------------------------------------ building
    def add_vehicle(self, spawn: VehicleSpawn) -> int:
        """Place a vehicle; returns its numeric uid.  Raises if the id is taken or the lane
        does not exist at ``s_m``."""
        if spawn.vehicle_id in self._fleet or spawn.vehicle_id in self._infrastructure:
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
        d = float(self.road.lane_center_offset_m(np.array([spawn.lane]), np.array([spawn.s_m]))[0])
        yaw = float(self.road.heading_yaw_rad(spawn.s_m - dyn.length_m / 2.0))
        self._fleet.append(
            spawn.vehicle_id,
            s_m=spawn.s_m, d_m=d, v_mps=spawn.speed_mps, a_mps2=0.0, a_cmd_mps2=0.0,
            rel_yaw_rad=0.0, yaw_rad=yaw, yaw_rate_rps=0.0,
            length_m=dyn.length_m, width_m=dyn.width_m,
            accel_max_mps2=dyn.max_accel_mps2, decel_max_mps2=dyn.max_decel_mps2,
            jerk_mps3=dyn.jerk_limit_mps3, tau_s=dyn.actuator_lag_s,
            v0_mps=v0_abs, v0_factor=spawn.desired_speed_factor,
            headway_s=idm.time_headway_s, idm_accel_mps2=idm.max_accel_mps2,
            idm_decel_mps2=idm.comfortable_decel_mps2, min_gap_m=idm.min_gap_m,
            idm_delta=idm.delta,
            politeness=mob.politeness if mob else 0.0,
            safe_decel_mps2=mob.safe_decel_mps2 if mob else 4.0,
            threshold_mps2=mob.threshold_mps2 if mob else 0.0,
            keep_right_mps2=mob.keep_right_bias_mps2 if mob else 0.0,
            mobil_lc_duration_s=mob.lane_change_duration_s if mob else drv.lane_change_duration_s,
            cooldown_s=mob.cooldown_s if mob else 0.0, cooldown_until_s=self.time_s,
            lc_progress=0.0, lc_duration_s=1.0, distance_m=0.0, time_in_s=0.0,
            brake=0.0, throttle=0.0,
            uid=uid, kind=spawn.kind, lane=spawn.lane, lc_from=spawn.lane, lc_to=-1,
            mobil=mob is not None and spawn.kind != KIND_CARMA, crashed=False, robotic=False)
        self._changed()
        if spawn.kind == KIND_CARMA:
            self._humans.add(spawn.vehicle_id, drv, dyn, spawn.acc_switch_on)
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
            factors = phases.draw_speed_factors(rng, n, spec.desired_speed_factor_mean,
                                                spec.desired_speed_factor_std)
            for k in range(n):
                s = lane.start_m + (k + 0.5) * spacing + jitter[k]
                length = spec.dynamics.length_m
                if s - length < lane.start_m or s > lane.end_m - 50.0:
                    continue
                limit = lane.speed_limit_at(s)
                v = phases.insertion_speed(self._fleet, lane_idx, s, length,
                                           min(spec.speed_mps, limit * factors[k]), spec.idm)
                if v is None:
                    continue
                self._add_traffic(lane_idx, s, v, spec.dynamics, spec.idm, spec.mobil, factors[k])
                added += 1
        return added

    @property
    def infrastructure_ids(self) -> list[str]:
        """Ids of the fixed radio nodes, in the order they were added."""
        return list(self._infrastructure)

    def add_infrastructure(self, node_id: str, s_m: float, d_m: float) -> None:
        """A fixed radio node (RSU) at road coordinates ``(s_m, d_m)``."""
        if node_id in self._infrastructure or node_id in self._fleet:
            raise SimError(f"radio node id {node_id!r} is already in the world")
        e, n, _, _ = self.road.to_enu(s_m, d_m)
        self._infrastructure[node_id] = (float(e), float(n))
        self._radio_positions = None

    def schedule(self, event: SpeedDisturbance | BrakeTap | AccSwitch | DriverFault | CutIn) -> None:
        """Schedule a scripted event (its vehicle must exist when it fires)."""
        at = event.start_s if isinstance(event, SpeedDisturbance) else event.at_s
        self._scheduled.append((at, len(self._scheduled), event))
        self._scheduled.sort(key=lambda x: (x[0], x[1]))

    def add_radio_degradation(self, degradation: Degradation) -> None:
        """A radio degradation over its time window (also reported as an event when it starts)."""
        self.radio.add_degradation(degradation)
        self._scheduled.append((degradation.start_s, len(self._scheduled), degradation))
        self._scheduled.sort(key=lambda x: (x[0], x[1]))

    # ------------------------------------------------------------------ inputs
    def set_actuator_command(self, vehicle_id: str, mode: int, speed_mps: float = 0.0,
                             accel_mps2: float = 0.0) -> None:
        """The robotic controller's command (SimActuatorCommand), stamped with world time."""
        self._humans.set_command(vehicle_id, self._fleet, mode, speed_mps, accel_mps2, self.time_s)

    def instruct(self, vehicle_id: str, action: int) -> None:
        """A UI instruction to the human driver (UiInstruction.action)."""
        self._humans.instruct(vehicle_id, self._fleet, action, self.time_s)

    def transmit(self, frame: Frame, now_s: float | None = None) -> list[Delivery]:
        """A radio frame sent at ``now_s`` (default: world time) from where the nodes are
        now; returns the receptions scheduled (collect them with ``radio.due``)."""
        t = self.time_s if now_s is None else now_s
        return self.radio.transmit(frame, t, self._radio_positions_now())

    # ------------------------------------------------------------------ outputs
    @property
    def vehicle_ids(self) -> list[str]:
        return list(self._fleet.names)

    @property
    def fleet(self) -> Fleet:
        """Every vehicle as named columns (:class:`carma.sim.fleet.Fleet`): read them; only
        the world writes them."""
        return self._fleet

    @property
    def carma_ids(self) -> list[str]:
        humans = self._humans
        return [n for n in self._fleet.names if n in humans]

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
        return dict(self._radio_positions_now())

    def _radio_positions_now(self) -> dict[str, tuple[float, float]]:
        if self._radio_positions is None:
            f = self._fleet
            out = dict(self._infrastructure)
            idx = [i for i, n in enumerate(f.names) if n in self._humans]
            if idx:
                e, n, _, _ = self.road.to_enu(f.s_m[idx] - f.length_m[idx] / 2.0, f.d_m[idx])
                for k, i in enumerate(idx):
                    out[f.names[i]] = (float(e[k]), float(n[k]))
            self._radio_positions = out
        return self._radio_positions

    def truth(self, vehicle_ids: list[str] | None = None) -> list[VehicleTruth]:
        """Ground truth of the named vehicles (default: all), geodetic conversion vectorised."""
        return [VehicleTruth(*row) for row in self.truth_rows(vehicle_ids)]

    def truth_rows(self, vehicle_ids: list[str] | None = None) -> list[tuple]:
        """The values :meth:`truth` gives, each vehicle's as a plain tuple in
        :class:`VehicleTruth` field order (no object per vehicle: for publishing every
        vehicle's truth every step)."""
        f = self._fleet
        if vehicle_ids is None:
            idx = np.arange(len(f))
        else:
            idx = np.array([self._index(v) for v in vehicle_ids], dtype=int)
        if len(idx) == 0:
            return []
        sc = f.s_m[idx] - f.length_m[idx] / 2.0
        e, n, _, _ = self.road.to_enu(sc, f.d_m[idx])
        lat, lon, alt = self.road.to_geodetic(sc, f.d_m[idx])
        lat, lon, alt = np.atleast_1d(lat), np.atleast_1d(lon), np.atleast_1d(alt)
        rank = np.atleast_1d(self.road.lane_rank(f.lane[idx], sc))
        heading = (90.0 - np.degrees(f.yaw_rad[idx])) % 360.0
        names = f.names
        humans = self._humans
        now = self.time_s
        acc_on, overriding = [], []
        for i in idx.tolist():
            st = humans.get(names[i])
            acc_on.append(bool(st.acc_switch_on) if st else False)
            overriding.append(bool(st and now < st.tap_until_s))
        return list(zip(
            [names[i] for i in idx.tolist()], f.uid[idx].tolist(), f.kind[idx].tolist(),
            [now] * len(idx), lat.tolist(), lon.tolist(), alt.tolist(), heading.tolist(),
            f.v_mps[idx].tolist(), f.a_mps2[idx].tolist(), f.yaw_rate_rps[idx].tolist(),
            rank.tolist(), f.lane[idx].tolist(), f.length_m[idx].tolist(), f.width_m[idx].tolist(),
            f.brake[idx].tolist(), f.throttle[idx].tolist(), acc_on, overriding,
            f.robotic[idx].tolist(), f.s_m[idx].tolist(), f.d_m[idx].tolist(),
            np.atleast_1d(e).tolist(), np.atleast_1d(n).tolist(), f.yaw_rad[idx].tolist(),
            f.crashed[idx].tolist()))

    def surroundings(self, vehicle_id: str) -> list[ObjectTruth]:
        """Every other road user within the surroundings range, in the host body frame."""
        f = self._fleet
        h = self._index(vehicle_id)
        if self._fleet_enu is None:
            e, n, _, _ = self.road.to_enu(f.s_m - f.length_m / 2.0, f.d_m)
            self._fleet_enu = (e, n, f.v_mps * np.cos(f.yaw_rad), f.v_mps * np.sin(f.yaw_rad))
        e, n, ve, vn = self._fleet_enu
        de, dn = e - e[h], n - n[h]
        near = np.hypot(de, dn) <= self.config.surroundings_range_m
        near[h] = False
        idx = np.nonzero(near)[0]
        c, s = math.cos(f.yaw_rad[h]), math.sin(f.yaw_rad[h])
        rve, rvn = ve[idx] - ve[h], vn[idx] - vn[h]
        x = (c * de[idx] + s * dn[idx]).tolist()
        y = (-s * de[idx] + c * dn[idx]).tolist()
        vx = (c * rve + s * rvn).tolist()
        vy = (-s * rve + c * rvn).tolist()
        rel = ((f.yaw_rad[idx] - f.yaw_rad[h] + math.pi) % (2 * math.pi) - math.pi).tolist()
        names, humans = f.names, self._humans
        uids, lengths, widths = f.uid[idx].tolist(), f.length_m[idx].tolist(), f.width_m[idx].tolist()
        return [ObjectTruth(uids[k], names[i], x[k], y[k], vx[k], vy[k], lengths[k], widths[k],
                            rel[k], names[i] in humans)
                for k, i in enumerate(idx.tolist())]

    def signal_states(self) -> list[SignalGroupState]:
        """Every signal group's state now (:meth:`carma.sim.signals.SignalHeads.states`):
        what its controller last set, or the road's fixed-time plan where none drives it."""
        return self._signals.states(self.time_s)

    def signal_controlled(self, intersection_id: int) -> bool:
        """True once a controller drives the heads of ``intersection_id``."""
        return self._signals.controlled(intersection_id)

    def set_signal_heads(self, intersection_id: int, states: dict[int, tuple[int, float]]) -> None:
        """Show ``{group id: (state, time to change [s])}`` at ``intersection_id`` from now on
        (:meth:`carma.sim.signals.SignalHeads.set`: the controller decides, the world shows
        and enforces)."""
        self._signals.set(intersection_id, states, self.time_s)

    @property
    def red_violations(self) -> list[dict]:
        """Every stop line crossed on red: one dict per crossing (vehicle, kind, intersection,
        group, lane, time_s, speed_mps); also a ``red_violation`` event."""
        return self._signals.red_violations

    def distances(self) -> dict[str, tuple[float, float]]:
        """(distance_m, time_in_world_s) of every named (non-traffic) vehicle, present or gone."""
        f = self._fleet
        out = dict(self.departed)
        for i, name in enumerate(f.names):
            if f.kind[i] != KIND_TRAFFIC:
                out[name] = (float(f.distance_m[i]), float(f.time_in_s[i]))
        return out

    def traffic_mean_speed_mps(self) -> float:
        f = self._fleet
        mask = f.kind == KIND_TRAFFIC
        return float(np.mean(f.v_mps[mask])) if np.any(mask) else 0.0

    # ------------------------------------------------------------------ the step
    def step(self, dt: float | None = None) -> None:
        """Advance the world by one fixed step (``dt`` defaults to ``config.step_s``)."""
        dt = self.config.step_s if dt is None else dt
        if not dt > 0.0:
            raise SimError(f"world step dt must be positive, got {dt}")
        self._changed()
        self._fire_scheduled()
        self._humans.run_takeovers(self._fleet, self.time_s)
        self._run_flows()
        f, lanes, now = self._fleet, self._lanes, self.time_s
        if len(f):
            signals = self.signal_states()
            index = LaneIndex(f.s_m, f.lane, f.second_lane())
            acc, leaders = phases.car_following(f, lanes, signals, index)
            phases.track_disturbances(f, lanes, signals, leaders, acc, self._disturbances, now)
            human_acc = acc.copy()  # what MOBIL weighs: accelerations as humans would drive
            acc = self._humans.apply_controls(f, leaders, acc, now)
            self._run_cut_ins()
            for k, target in phases.mobil_lane_changes(f, lanes, signals, index, leaders,
                                                       human_acc, now):
                self._start_lane_change(k, target, float(f.mobil_lc_duration_s[k]))
            self._humans.prompted_lane_changes(f, lanes, signals, index, now, self._start_lane_change)
            s_before = f.s_m.copy() if signals else None
            for k, lane in phases.integrate(f, self.road, acc, dt):
                if f.kind[k] != KIND_TRAFFIC:
                    self._record(WorldEvent(now + dt, "lane_change_completed", (f.names[k],),
                                            f"now in lane {lane}"))
            if s_before is not None:
                for event in self._signals.red_crossings(f, signals, s_before, now + dt):
                    self._record(event)
            self._remove_departed()
            self._check_collisions()
        self.time_s = round(self.time_s + dt, 9)
        self.steps += 1
        self._changed()

    # ------------------------------------------------------------------ internals
    def _changed(self) -> None:
        """The fleet moved or changed: drop the cached outputs."""
        self._radio_positions = None
        self._fleet_enu = None

    def _emit(self, kind: str, ids: tuple[str, ...], detail: str = "", data: dict | None = None):
        self._record(WorldEvent(self.time_s, kind, ids, detail, data or {}))

    def _record(self, event: WorldEvent) -> None:
        self._events.append(event)
        self.event_log.append(event)

    def _index(self, vehicle_id: str) -> int:
        k = self._fleet.row(vehicle_id)
        if k is None:
            raise UnknownVehicleError(f"no vehicle {vehicle_id!r} in the world")
        return k

    def _start_lane_change(self, k: int, target: int, duration_s: float) -> None:
        f = self._fleet
        phases.start_lane_change(f, k, target, duration_s, self.time_s)
        if f.kind[k] != KIND_TRAFFIC:
            self._emit("lane_change_started", (f.names[k],), f"lane {f.lane[k]} -> {target}")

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
                fs.factor = float(phases.draw_speed_factors(
                    rng, 1, spec.desired_speed_factor_mean, spec.desired_speed_factor_std)[0])
            speed = min(spec.entry_speed_mps, fs.factor * lane.speed_limit_at(s))
            v = phases.insertion_speed(self._fleet, spec.lane, s, spec.dynamics.length_m, speed,
                                       spec.idm)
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
                if f.kind[i] == KIND_CARMA:
                    # The vehicle's operator sets it as speed limits (carma.sim.scenario): the
                    # world only announces it and never forces a CARMA vehicle's motion.
                    self._emit("speed_disturbance", (ev.vehicle_id,),
                               f"to {ev.target_speed_mps:.2f} m/s, hold {ev.hold_s:.1f} s (operator speed limit)")
                    continue
                v_ret = ev.return_speed_mps if ev.return_speed_mps is not None else (
                    phases.desired_speed(f, self._lanes, np.array([i]))[0])
                v_start = float(f.v_mps[i])
                self._disturbances[ev.vehicle_id] = ActiveDisturbance(
                    ev, v_start, float(v_ret), ev.end_time_s(v_start, float(v_ret)))
                self._emit("speed_disturbance", (ev.vehicle_id,),
                           f"to {ev.target_speed_mps:.2f} m/s, hold {ev.hold_s:.1f} s")
            elif isinstance(ev, BrakeTap):
                self._humans.state(ev.vehicle_id, self._fleet)
                self._humans.brake_tap(ev.vehicle_id, self._fleet, "scripted brake tap", self.time_s)
            elif isinstance(ev, AccSwitch):
                self._humans.state(ev.vehicle_id, self._fleet).acc_switch_on = ev.on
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
            k, h = f.row(ev.cutter_id), f.row(ev.vehicle_id)
            if k is None or h is None or self.time_s > ev.at_s + ev.give_up_s:
                self._cut_ins.remove(ev)
                continue
            if f.lc_to[k] >= 0 or abs(int(f.lane[k]) - int(f.lane[h])) != 1:
                continue
            gap = float(f.s_m[k] - f.length_m[k] - f.s_m[h])
            if 0.0 < gap <= ev.time_gap_s * max(float(f.v_mps[h]), 0.1):
                self._cut_ins.remove(ev)
                self._start_lane_change(k, int(f.lane[h]), ev.duration_s)

    def _remove_departed(self) -> None:
        f = self._fleet
        gone = phases.departed(f, self.road)
        if not np.any(gone):
            return
        for k in np.nonzero(gone)[0]:
            name = f.names[k]
            if f.kind[k] == KIND_TRAFFIC:
                self.traffic_left += 1
            else:
                self.departed[name] = (float(f.distance_m[k]), float(f.time_in_s[k]))
                self._emit("left", (name,), "reached the end of the road")
            self._humans.remove(name)
            self._disturbances.pop(name, None)
        f.keep(~gone)

    def _check_collisions(self) -> None:
        f = self._fleet
        pairs = phases.overlapping(f, self.road)
        now = {(int(f.uid[i]), int(f.uid[j])) for i, j in pairs}
        for i, j in pairs:
            key = (int(f.uid[i]), int(f.uid[j]))
            if key in self._contacts:
                continue
            self.collision_count += 1
            rel = abs(float(f.v_mps[i] - f.v_mps[j]))
            self._record(WorldEvent(
                self.time_s + self.config.step_s, "collision", (f.names[i], f.names[j]),
                f"relative speed {rel:.2f} m/s", {"relative_speed_mps": rel}))
            if self.config.collision_policy == "stop":
                phases.halt(f, (i, j))
        self._contacts = now
