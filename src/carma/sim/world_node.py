"""The world as a node: the simulated device bus between the world and simulated drivers.

``WorldNode`` (name ``world``, namespace ``/sim``) steps a :class:`World` on a timer of
the context clock and talks to everything else only through messages, so it can run in
another process:

* publishes, every step, ``/<vehicle>/sim/truth`` (SimVehicleTruth) and
  ``/<vehicle>/sim/surroundings`` (SimObjectList, host body frame) for each CARMA vehicle;
* subscribes ``/<vehicle>/sim/actuator_cmd`` (SimActuatorCommand) and
  ``/<vehicle>/ui/instructions`` (UiInstruction: lane-change prompts, take control);
* subscribes ``/sim/radio/tx`` (SimRadioFrame) and publishes each surviving reception on
  ``/<receiver>/sim/radio/rx`` at its delivery time (exact, not rounded to the step);
* subscribes ``/<infra>/sim/signal_heads`` (SimSignalState) of every infrastructure node:
  a signal controller's command for the heads of its intersection (the world then shows
  it instead of the road's fixed-time plan, and enforces it);
* publishes ``/sim/events`` (SimEvent), ``/<vehicle>/sim/faults`` (SimFault),
  ``/sim/world_state`` (SimWorldState) and ``/sim/signals`` (SimSignalState, one message per
  intersection) at configurable rates.

The world comes from the ``world=`` keyword (the runner builds it) or is built from the
``scenario`` parameter and the context seed.

Time.  The world always advances in whole fixed steps of ``step_s``.  On the simulated
clock each tick is exactly one step.  On the wall clock (``--realtime``) a tick may come
late (a slow callback, a loaded machine); the tick then integrates as many fixed steps
as the clock has advanced (at most ``max_catchup_steps`` per tick, the rest on the next
ticks), so no simulated motion is lost.  Each late tick counts as an overrun; the
worst lateness, the catch-up steps and any time given up beyond ``max_lag_s`` are kept in
:attr:`WorldNode.timing` (see :meth:`WorldNode.timing_report`), logged when they happen
and summarised when the node shuts down.  Truth is stamped with the world time it
describes, so a world that is catching up never publishes a state as newer than it is.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from carma import msgs
from carma.core import Node
from carma.msgs import carma_msgs
from carma.sim.errors import SimError
from carma.sim.events import WorldEvent
from carma.sim.radio import CHANNEL_CELLULAR, CHANNEL_DSRC, Frame
from carma.sim.world import VehicleTruth, World

__all__ = ["WorldNode", "truth_message"]


def truth_message(t: VehicleTruth, stamp_s: float, header=None):
    """A SimVehicleTruth message from a :class:`VehicleTruth` (``header`` may be shared)."""
    return _truth_message_row(tuple(getattr(t, name) for name in _TRUTH_FIELDS), stamp_s, header)


_TRUTH_FIELDS = tuple(VehicleTruth.__dataclass_fields__)


def _truth_message_row(r: tuple, stamp_s: float, header=None):
    """A SimVehicleTruth message from one row of :meth:`World.truth_rows` (fields in
    :class:`VehicleTruth` order; building no VehicleTruth on the way)."""
    return carma_msgs.SimVehicleTruth(
        header=header if header is not None else msgs.header(stamp_s, "earth"),
        vehicle_id=r[0], latitude_deg=r[4], longitude_deg=r[5], altitude_m=r[6],
        heading_deg=r[7], speed_mps=r[8], accel_mps2=r[9], yaw_rate_rps=r[10],
        lane_index=r[11], length_m=r[13], width_m=r[14], brake_pedal=r[15],
        throttle_pedal=r[16], acc_switch_on=r[17], driver_override=r[18],
        actuators_enabled=r[19])


def _every(rate_hz: float, step_s: float) -> int:
    """Publish every N steps for ``rate_hz`` (0 = never)."""
    if rate_hz <= 0.0:
        return 0
    return max(1, int(round(1.0 / (rate_hz * step_s))))


class WorldNode(Node):
    """The simulated world on the device bus (see the module docstring)."""

    @dataclass
    class Params:
        scenario: str = ""  # used only when no world= is given: a shipped name or a path
        step_s: float = field(default=0.0, metadata={"min": 0.0, "unit": "s"})  # 0: scenario's
        world_state_rate_hz: float = field(default=-1.0, metadata={"unit": "Hz"})  # <0: scenario's
        signal_rate_hz: float = field(default=-1.0, metadata={"unit": "Hz"})
        publish_surroundings: bool = True
        # Real time only: steps one late tick may integrate to catch up with the clock.
        max_catchup_steps: int = field(default=10, metadata={"min": 1})
        # Real time only: the world never lags the clock by more; beyond it time is
        # given up (counted in timing["dropped_s"]) rather than lagging without bound.
        max_lag_s: float = field(default=2.0, metadata={"min": 0.0, "unit": "s"})

    def __init__(self, context, name: str = "world", namespace: str = "/sim", params=None,
                 *, world: World | None = None, **kwargs) -> None:
        super().__init__(context, name, namespace, params, **kwargs)
        self.world = world
        self.scenario = None
        self.stats = {"steps": 0, "frames_rx": 0, "bad_frames": 0, "bad_commands": 0}
        #: Real-time bookkeeping (all zero on the simulated clock): ticks that came late
        #: (``overruns``), extra steps integrated to catch up (``catchup_steps``), the
        #: worst lateness of a tick behind its step (``worst_lag_s``), how far the world
        #: is behind the clock now (``behind_s``) and time given up (``dropped_s``).
        self.timing = {"ticks": 0, "overruns": 0, "catchup_steps": 0, "worst_lag_s": 0.0,
                       "behind_s": 0.0, "dropped_s": 0.0}
        self._last_overrun_log_s = -math.inf
        self._unbounded = False

    # ------------------------------------------------------------------ lifecycle
    def on_configure(self) -> None:
        p = self.params
        self._offset_s = 0.0  # context time minus world time (see on_activate)
        world_state_rate, signal_rate = p.world_state_rate_hz, p.signal_rate_hz
        if self.world is None:
            from carma.sim.scenario import build_world, load_scenario
            if not p.scenario:
                raise ValueError("world node: give world= or the 'scenario' parameter")
            self.scenario = load_scenario(p.scenario)
            self.world = build_world(self.scenario, self.context.seed, p.step_s or None)
            if world_state_rate < 0:
                world_state_rate = self.scenario.world.world_state_rate_hz
            if signal_rate < 0:
                signal_rate = self.scenario.world.signal_rate_hz
        world = self.world
        self.step_s = p.step_s or world.config.step_s
        self._state_every = _every(10.0 if world_state_rate < 0 else world_state_rate, self.step_s)
        self._signal_every = _every(10.0 if signal_rate < 0 else signal_rate, self.step_s)
        self._truth_pub, self._surround_pub, self._fault_pub = {}, {}, {}
        for vid in world.carma_ids:
            self._truth_pub[vid] = self.create_publisher(carma_msgs.SimVehicleTruth, f"/{vid}/sim/truth")
            self._surround_pub[vid] = self.create_publisher(carma_msgs.SimObjectList,
                                                            f"/{vid}/sim/surroundings")
            self._fault_pub[vid] = self.create_publisher(carma_msgs.SimFault, f"/{vid}/sim/faults")
            self.create_subscription(carma_msgs.SimActuatorCommand, f"/{vid}/sim/actuator_cmd",
                                     lambda m, v=vid: self._on_command(v, m))
            self.create_subscription(carma_msgs.UiInstruction, f"/{vid}/ui/instructions",
                                     lambda m, v=vid: self._on_instruction(v, m))
        self._rx_pub = {node: self.create_publisher(carma_msgs.SimRadioFrame, f"/{node}/sim/radio/rx")
                        for node in world.radio_positions()}
        self.create_subscription(carma_msgs.SimRadioFrame, "/sim/radio/tx", self._on_tx)
        # An infrastructure node's signal controller drives the heads of its intersection
        # through its device bus (as a vehicle's controller driver sends actuator commands).
        for node in world.infrastructure_ids:
            self.create_subscription(carma_msgs.SimSignalState, f"/{node}/sim/signal_heads",
                                     lambda m, n=node: self._on_signal_heads(n, m))
        self._event_pub = self.create_publisher(carma_msgs.SimEvent, "/sim/events")
        self._state_pub = self.create_publisher(carma_msgs.SimWorldState, "/sim/world_state")
        self._signal_pub = self.create_publisher(carma_msgs.SimSignalState, "/sim/signals")
        self.create_timer(self.step_s, self._tick)

    def on_activate(self) -> None:
        # Scenario times (events, flows, signal plans) count from the world's start; the
        # context clock may be simulated (starting at 0) or the wall clock (Unix time), so
        # the node keeps the offset between the two and converts at its boundary.
        if self.world.steps == 0:
            self._offset_s = self.now() - self.world.time_s

    def _world_time(self, t_s: float) -> float:
        return t_s - self._offset_s

    # ------------------------------------------------------------------ inputs
    def _on_command(self, vehicle_id: str, msg) -> None:
        if vehicle_id not in self.world.carma_ids:
            return  # the vehicle has left the road
        try:
            self.world.set_actuator_command(vehicle_id, int(msg.mode), float(msg.speed_mps),
                                            float(msg.accel_mps2))
        except SimError as exc:  # a bad command is logged; it must not stop the world
            self.stats["bad_commands"] += 1
            self.log.warn(f"actuator command for {vehicle_id} rejected: {exc}")

    def _on_signal_heads(self, node_id: str, msg) -> None:
        """A signal controller's command: show these states from the next step on."""
        try:
            self.world.set_signal_heads(int(msg.intersection_id), {
                int(g.group_id): (int(g.state), float(g.time_to_change_s)) for g in msg.groups})
        except SimError as exc:  # a bad command is logged; it must not stop the world
            self.stats["bad_commands"] += 1
            self.log.warn(f"signal heads command from {node_id} rejected: {exc}")

    def _on_instruction(self, vehicle_id: str, msg) -> None:
        if vehicle_id in self.world.carma_ids:
            self.world.instruct(vehicle_id, int(msg.action))

    def _on_tx(self, msg) -> None:
        now = self.now()
        channel = int(msg.channel)
        if channel not in (CHANNEL_DSRC, CHANNEL_CELLULAR) or (
                channel == CHANNEL_CELLULAR and not msg.target_id):
            self.stats["bad_frames"] += 1
            self.log.warn(f"radio frame from {msg.sender_id!r} dropped: channel {channel}, "
                          f"target {msg.target_id!r}")
            return
        t_world = self._world_time(now)
        frame = Frame(channel, msg.sender_id, bytes(np.asarray(msg.payload, dtype=np.uint8)),
                      msg.target_id, int(msg.psid), t_world)
        deliveries = self.world.transmit(frame, t_world)
        for t in sorted({d.time_s for d in deliveries}):
            self.context.executor.call_at(max(t + self._offset_s, now), self._deliver)

    def _deliver(self) -> None:
        if not self._active:
            return
        for d in self.world.radio.due(self._world_time(self.now())):
            pub = self._rx_pub.get(d.receiver_id)
            if pub is None:
                continue
            f = d.frame
            # Each receiver's message has its own reception stamp; the payload is a
            # read-only view of the frame's immutable bytes (no copy per receiver, and no
            # receiver can change what another hears).
            pub.publish(carma_msgs.SimRadioFrame(
                header=msgs.header(d.time_s + self._offset_s), channel=f.channel, sender_id=f.sender_id,
                target_id=f.target_id, psid=f.psid, payload=np.frombuffer(f.payload, dtype=np.uint8)))
            self.stats["frames_rx"] += 1

    # ------------------------------------------------------------------ the step
    def _tick(self) -> None:
        world = self.world
        step = self.step_s
        now = self.now()
        if world.steps == 0:  # the first step: on a wall clock, spinning may start late
            self._offset_s = now - step - world.time_s
        n = self._steps_due(now)
        if n == 0:
            return
        state_before, signal_before = world.steps, world.steps
        for _ in range(n):
            world.step(step)
        self.stats["steps"] += n
        # Stamp with the world time reached; on the simulated clock (and whenever the
        # world is on time) that is ``now`` exactly.
        stamp = now if self.timing["behind_s"] < 1e-6 else world.time_s + self._offset_s
        for ev in world.drain_events():
            self._publish_event(ev)
        carma_ids = world.carma_ids
        if carma_ids:
            for row in world.truth_rows(carma_ids):
                self._truth_pub[row[0]].publish(_truth_message_row(row, stamp))
            if self.params.publish_surroundings:
                for vid in carma_ids:
                    self._publish_surroundings(vid, stamp)
        if self._state_every and world.steps // self._state_every != state_before // self._state_every:
            self._publish_world_state(stamp)
        if (self._signal_every and world.road.signals
                and world.steps // self._signal_every != signal_before // self._signal_every):
            self._publish_signals(stamp)

    def _steps_due(self, now: float) -> int:
        """Whole steps between the world's time and the clock, bounded per tick; updates
        :attr:`timing`.  Exactly 1 on the simulated clock."""
        step = self.step_s
        timing = self.timing
        timing["ticks"] += 1
        behind = self._world_time(now) - self.world.time_s
        n = int(math.floor(behind / step + 1e-6))
        if n > 1:
            late = behind - step
            timing["overruns"] += 1
            timing["worst_lag_s"] = max(timing["worst_lag_s"], late)
            if self._unbounded:
                timing["catchup_steps"] += n - 1
                timing["behind_s"] = max(0.0, behind - n * step)
                return n
            limit = self.params.max_catchup_steps
            # Give up what lies beyond max_lag_s after this tick's catch-up.
            excess = (n - min(n, limit)) * step - self.params.max_lag_s
            if excess > 0.0:
                drop = int(math.ceil(excess / step - 1e-6))
                self._offset_s += drop * step
                timing["dropped_s"] = round(timing["dropped_s"] + drop * step, 9)
                n -= drop
                behind -= drop * step
            timing["catchup_steps"] += min(n, limit) - 1
            if now - self._last_overrun_log_s >= 5.0:
                self._last_overrun_log_s = now
                self.log.warn(f"world tick {late:.3f} s late: integrating {min(n, limit)} steps to catch up "
                              f"({timing['overruns']} overruns so far, worst {timing['worst_lag_s']:.3f} s, "
                              f"{timing['dropped_s']:.1f} s dropped)")
            n = min(n, limit)
        timing["behind_s"] = max(0.0, behind - n * step)
        return n

    def catch_up(self) -> int:
        """Integrate every whole step the clock has advanced since the last tick, with no
        per-tick bound and nothing dropped (real time: the runner calls it once after
        spinning, so the world covers the whole run even if the stack was lagging at the
        end -- the vehicles keep their last commands, as they would); returns the steps
        integrated."""
        if self.world.steps == 0:
            return 0
        before = self.world.steps
        self._unbounded = True
        try:
            self._tick()
        finally:
            self._unbounded = False
        return self.world.steps - before

    def timing_report(self) -> dict:
        """Integrated simulated time against the clock, for the session report.

        ``clock_s`` is the time the clock advanced since the world's start;
        ``integrated_fraction`` is the integrated time over the whole steps that were due
        (integrated + dropped + whole steps still due; the part of a step not yet due
        counts for neither)."""
        world = self.world
        timing = self.timing
        integrated = round(world.time_s - world.start_time_s, 9)
        clock = integrated + timing["behind_s"] + timing["dropped_s"]
        due = integrated + timing["dropped_s"] + math.floor(timing["behind_s"] / self.step_s + 1e-6) * self.step_s
        return {
            "integrated_s": integrated,
            "clock_s": round(clock, 6),
            "integrated_fraction": round(integrated / due, 6) if due > 0 else 1.0,
            "overruns": self.timing["overruns"],
            "catchup_steps": self.timing["catchup_steps"],
            "worst_lag_s": round(self.timing["worst_lag_s"], 6),
            "behind_s": round(self.timing["behind_s"], 6),
            "dropped_s": self.timing["dropped_s"],
        }

    def on_shutdown(self) -> None:
        t = self.timing
        if t["overruns"]:
            self.log.warn(f"world timing: {t['overruns']} late ticks of {t['ticks']}, {t['catchup_steps']} "
                          f"catch-up steps, worst {t['worst_lag_s']:.3f} s late, {t['dropped_s']:.1f} s dropped")

    def _publish_event(self, ev: WorldEvent) -> None:
        value = float(ev.data.get("relative_speed_mps", ev.data.get("duration_s", 0.0)))
        self._event_pub.publish(carma_msgs.SimEvent(
            header=msgs.header(ev.time_s + self._offset_s), kind=ev.code, kind_name=ev.kind,
            vehicle_ids=list(ev.vehicle_ids), detail=ev.detail, value=value))
        if ev.kind == "collision":
            self.log.warn(f"collision {ev.vehicle_ids[0]} / {ev.vehicle_ids[1]}: {ev.detail}")
        if ev.kind == "driver_fault":
            vid = ev.vehicle_ids[0]
            pub = self._fault_pub.get(vid)
            if pub is not None:
                pub.publish(carma_msgs.SimFault(
                    header=msgs.header(ev.time_s + self._offset_s), vehicle_id=vid, device=ev.data["device"],
                    kind=ev.data["fault"], duration_s=float(ev.data["duration_s"])))

    def _publish_surroundings(self, vehicle_id: str, now: float) -> None:
        objects = [carma_msgs.SimObject(
            id=o.uid, x_m=o.x_m, y_m=o.y_m, vx_mps=o.vx_mps, vy_mps=o.vy_mps,
            length_m=o.length_m, width_m=o.width_m, heading_rad=o.heading_rad,
            object_class=carma_msgs.ExternalObject.CLASS_VEHICLE, connected=o.connected,
            vehicle_id=o.vehicle_id) for o in self.world.surroundings(vehicle_id)]
        self._surround_pub[vehicle_id].publish(carma_msgs.SimObjectList(
            header=msgs.header(now, f"{vehicle_id}/base_link"), vehicle_id=vehicle_id,
            objects=objects))

    def _publish_world_state(self, now: float) -> None:
        rows = self.world.truth_rows()
        head = msgs.header(now, "earth")
        self._state_pub.publish(carma_msgs.SimWorldState(
            header=head, road=self.world.road.name, step=self.world.steps,
            collisions=self.world.collision_count,
            vehicles=[_truth_message_row(r, now, head) for r in rows],
            kinds=np.array([r[2] for r in rows], dtype=np.uint8),
            downtrack_m=np.array([r[20] for r in rows], dtype=float)))

    def _publish_signals(self, now: float) -> None:
        road = self.world.road
        states = self.world.signal_states()
        for plan in road.signals:
            groups = []
            for g_spec, st in zip(plan.groups, [s for s in states if s.intersection_id == plan.intersection_id]):
                point = road.stop_line_point(g_spec)
                groups.append(carma_msgs.SimSignalGroup(
                    group_id=st.group_id, state=st.state, time_to_change_s=st.time_to_change_s,
                    lanes=np.array(st.lanes, dtype=np.int8),
                    stop_line_latitude_deg=point.latitude_deg,
                    stop_line_longitude_deg=point.longitude_deg,
                    stop_line_downtrack_m=st.stop_line_m))
            self._signal_pub.publish(carma_msgs.SimSignalState(
                header=msgs.header(now), intersection_id=plan.intersection_id, name=plan.name,
                cycle_s=plan.cycle_s, cycle_time_s=math.fmod(self._world_time(now) - plan.offset_s, plan.cycle_s) % plan.cycle_s,
                groups=groups))
