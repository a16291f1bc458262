"""The simulated human driver of each CARMA vehicle, and its robotic controller's command.

:class:`HumanDrivers` holds, per CARMA vehicle, what the human knows and does (the ACC
switch, the override latch after a brake tap, a lane-change prompt waiting for the
reaction time, a take-over coming) and the last robotic command
(``SimActuatorCommand``).  Each step the world asks it to

* :meth:`HumanDrivers.run_takeovers` -- a take-over request answered after
  ``takeover_reaction_s`` with a brake tap (which disengages the controller);
* :meth:`HumanDrivers.apply_controls` -- the robotic command where the controller is
  engaged (fresh command, ACC switch on, no override), else the human (IDM, a brake tap in
  progress); the human also taps the brake when time-to-collision under robotic control
  falls below ``override_ttc_s``;
* :meth:`HumanDrivers.prompted_lane_changes` -- prompted lane changes once the target lane
  is free enough (MOBIL safety criterion; from low speed the kinematic gap acceptance of
  :func:`low_speed_gap_ok`); a human whose lane ends leaves it on their own when the
  controller is not engaged.

Parameters are :class:`carma.sim.vehicles.HumanDriverParams`; randomness (the reaction
jitter) comes from the world's ``driver/<vehicle>`` stream only.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from carma.core.vehicle import speed_loop_accel_mps2
from carma.sim.errors import SimError, UnknownVehicleError
from carma.sim.fleet import Fleet
from carma.sim.phases import LaneTable, target_lane_check
from carma.sim.rng import RngStreams
from carma.sim.traffic import NO_VEHICLE, LaneIndex
from carma.sim.vehicles import HumanDriverParams, VehicleDynamics

__all__ = [
    "HumanDrivers",
    "HumanState",
    "Command",
    "low_speed_gap_ok",
    "MODE_DISABLED",
    "MODE_SPEED",
    "MODE_ACCEL",
    "ACTION_NONE",
    "ACTION_LANE_CHANGE_LEFT",
    "ACTION_LANE_CHANGE_RIGHT",
    "ACTION_TAKE_CONTROL",
]

# Same numbers as SimActuatorCommand / UiInstruction constants.
MODE_DISABLED, MODE_SPEED, MODE_ACCEL = 0, 1, 2
ACTION_NONE, ACTION_LANE_CHANGE_LEFT, ACTION_LANE_CHANGE_RIGHT, ACTION_TAKE_CONTROL = 0, 1, 2, 3

_TAP_BRAKE_PEDAL = 0.3  # brake pedal position a human's brake tap shows at least

#: ``emit(kind, vehicle_ids, detail, data)``: record a world event at the current time.
Emit = Callable[[str, tuple[str, ...], str, "dict | None"], None]
#: ``start(row, target_lane, duration_s)``: start a lane change (the world emits the event).
StartLaneChange = Callable[[int, int, float], None]


@dataclass
class Command:
    """The robotic controller's last command, stamped with the world time it arrived."""

    mode: int = MODE_DISABLED
    speed_mps: float = 0.0
    accel_mps2: float = 0.0
    time_s: float = -math.inf


@dataclass
class HumanState:
    """One CARMA vehicle's human and command."""

    driver: HumanDriverParams
    dynamics: VehicleDynamics
    acc_switch_on: bool
    command: Command = field(default_factory=Command)
    override_latched: bool = False  # after a brake tap, until the controller disables
    tap_until_s: float = -math.inf
    prompt_action: int = ACTION_NONE
    prompt_due_s: float = math.inf
    prompt_deadline_s: float = math.inf
    takeover_due_s: float = math.inf  # asked to take control: the human's hands and feet arrive then


class HumanDrivers:
    """The simulated humans of the CARMA vehicles (see the module docstring)."""

    def __init__(self, streams: RngStreams, emit: Emit) -> None:
        self._streams = streams
        self._emit = emit
        self.states: dict[str, HumanState] = {}  # insertion order: the order they act in

    # ------------------------------------------------------------------ membership
    def add(self, vehicle_id: str, driver: HumanDriverParams, dynamics: VehicleDynamics,
            acc_switch_on: bool) -> None:
        self.states[vehicle_id] = HumanState(driver, dynamics, acc_switch_on)

    def remove(self, vehicle_id: str) -> None:
        self.states.pop(vehicle_id, None)

    def __contains__(self, vehicle_id: object) -> bool:
        return vehicle_id in self.states

    def get(self, vehicle_id: str) -> HumanState | None:
        return self.states.get(vehicle_id)

    def state(self, vehicle_id: str, fleet: Fleet) -> HumanState:
        """The state of a CARMA vehicle in the world; raises UnknownVehicleError."""
        st = self.states.get(vehicle_id)
        if st is None or vehicle_id not in fleet:
            raise UnknownVehicleError(f"no CARMA vehicle {vehicle_id!r} in the world")
        return st

    # ------------------------------------------------------------------ inputs
    def set_command(self, vehicle_id: str, fleet: Fleet, mode: int, speed_mps: float,
                    accel_mps2: float, time_s: float) -> None:
        """A SimActuatorCommand; MODE_DISABLED also acknowledges an override."""
        st = self.state(vehicle_id, fleet)
        if mode not in (MODE_DISABLED, MODE_SPEED, MODE_ACCEL):
            raise SimError(f"actuator command for {vehicle_id}: unknown mode {mode}")
        if not (math.isfinite(speed_mps) and math.isfinite(accel_mps2)):
            raise SimError(f"actuator command for {vehicle_id}: non-finite value")
        st.command = Command(mode, max(0.0, speed_mps), accel_mps2, time_s)
        if mode == MODE_DISABLED:
            st.override_latched = False  # the controller acknowledged the override

    def instruct(self, vehicle_id: str, fleet: Fleet, action: int, time_s: float) -> None:
        """A UiInstruction to the human: a lane-change prompt (acted on after the reaction
        time, a repeat ignored), take control (after ``takeover_reaction_s``; a repeat does
        not delay one coming) or keep lane (forgets a prompt not yet acted on)."""
        st = self.state(vehicle_id, fleet)
        if action in (ACTION_LANE_CHANGE_LEFT, ACTION_LANE_CHANGE_RIGHT):
            k = fleet.row(vehicle_id)
            if fleet.lc_to[k] >= 0:
                return  # already changing lanes: a repeated prompt is the same instruction
            if st.prompt_action == action:
                return  # already about to act on it
            rng = self._streams.stream(f"driver/{vehicle_id}")
            delay = st.driver.reaction_time_s + rng.random() * st.driver.reaction_jitter_s
            st.prompt_action = action
            st.prompt_due_s = time_s + delay
            st.prompt_deadline_s = time_s + delay + st.driver.prompt_timeout_s
        elif action == ACTION_TAKE_CONTROL:
            st.takeover_due_s = min(st.takeover_due_s, time_s + st.driver.takeover_reaction_s)
        elif action == ACTION_NONE:
            st.prompt_action = ACTION_NONE

    # ------------------------------------------------------------------ outputs
    def overriding(self, vehicle_id: str, time_s: float) -> bool:
        """True while the human's brake tap lasts (SimVehicleTruth.driver_override)."""
        st = self.states.get(vehicle_id)
        return bool(st and time_s < st.tap_until_s)

    # ------------------------------------------------------------------ step phases
    def brake_tap(self, vehicle_id: str, fleet: Fleet, reason: str, time_s: float) -> None:
        """The human taps the brake: the pedal for ``brake_tap_duration_s`` and the override
        latched until the controller disables."""
        st = self.states[vehicle_id]
        st.tap_until_s = time_s + st.driver.brake_tap_duration_s
        k = fleet.row(vehicle_id)
        if k is None:
            raise UnknownVehicleError(f"no vehicle {vehicle_id!r} in the world")
        was_engaged = bool(fleet.robotic[k])
        st.override_latched = True
        self._emit("driver_override", (vehicle_id,), reason, {"was_engaged": was_engaged})

    def run_takeovers(self, fleet: Fleet, time_s: float) -> None:
        """Take-over requests whose reaction time has passed end in a brake tap."""
        for name, st in self.states.items():
            if st.takeover_due_s <= time_s + 1e-9:
                st.takeover_due_s = math.inf
                self.brake_tap(name, fleet, "operator asked to take control", time_s)

    def apply_controls(self, fleet: Fleet, leaders: np.ndarray, acc: np.ndarray,
                       time_s: float) -> np.ndarray:
        """Pedals of every vehicle from ``acc`` (the human's acceleration, written in place
        for CARMA vehicles) and the commanded acceleration within the plant's limits."""
        f = fleet
        f.robotic[:] = False
        f.brake[:] = np.clip(-acc / f.decel_max_mps2, 0.0, 1.0)
        f.throttle[:] = np.clip(acc / f.accel_max_mps2, 0.0, 1.0)
        for name, st in self.states.items():
            k = f.row(name)
            if k is None:
                continue
            cmd = st.command
            fresh = time_s - cmd.time_s <= st.dynamics.command_timeout_s + 1e-9
            engaged = (st.acc_switch_on and not st.override_latched and fresh
                       and cmd.mode != MODE_DISABLED and not f.crashed[k])
            if engaged and st.driver.override_ttc_s is not None:
                ld = leaders[0, k]
                if ld != NO_VEHICLE:
                    closing = f.v_mps[k] - f.v_mps[ld]
                    gap = f.s_m[ld] - f.length_m[ld] - f.s_m[k]
                    if closing > 0.0 and gap / closing < st.driver.override_ttc_s:
                        self.brake_tap(name, f, f"time-to-collision {gap / closing:.2f} s", time_s)
                        engaged = False
            tapping = time_s < st.tap_until_s
            if engaged:
                f.robotic[k] = True
                if cmd.mode == MODE_SPEED:
                    up, down = f.accel_max_mps2[k], f.decel_max_mps2[k]
                    lim_up = min(cmd.accel_mps2, up) if cmd.accel_mps2 > 0 else up
                    lim_dn = min(cmd.accel_mps2, down) if cmd.accel_mps2 > 0 else down
                    acc[k] = speed_loop_accel_mps2(cmd.speed_mps, float(f.v_mps[k]), lim_up, lim_dn,
                                                   st.dynamics.speed_gain_per_s)
                else:
                    acc[k] = cmd.accel_mps2
                f.brake[k] = 0.0
                f.throttle[k] = 0.0
            elif tapping:
                acc[k] = min(acc[k], -st.driver.brake_tap_decel_mps2)
                f.brake[k] = max(f.brake[k], _TAP_BRAKE_PEDAL)
                f.throttle[k] = 0.0
        return np.clip(acc, -f.decel_max_mps2, f.accel_max_mps2)

    def prompted_lane_changes(self, fleet: Fleet, lanes: LaneTable, signals: list, index: LaneIndex,
                              time_s: float, start: StartLaneChange) -> None:
        """Prompted lane changes of the humans whose reaction time has passed, through
        ``start``; without the controller engaged, a human whose lane ends is prompted by
        the road itself.  A prompt not acted on by its deadline is abandoned (an event)."""
        f = fleet
        for name, st in self.states.items():
            k = f.row(name)
            if k is None:
                continue
            lane_k = int(f.lane[k])
            if (st.prompt_action == ACTION_NONE and not f.robotic[k] and f.lc_to[k] < 0
                    and lanes.end_m[lane_k] < lanes.road_length_m - 1e-6
                    and f.s_m[k] >= lanes.change_from_m[lane_k]):
                st.prompt_action = ACTION_LANE_CHANGE_LEFT
                st.prompt_due_s = time_s
                st.prompt_deadline_s = math.inf
            if st.prompt_action == ACTION_NONE or time_s < st.prompt_due_s:
                continue
            if f.lc_to[k] >= 0:
                continue
            direction = +1 if st.prompt_action == ACTION_LANE_CHANGE_LEFT else -1
            target = np.array([f.lane[k] + direction])
            ok, _, _, _, _ = target_lane_check(f, lanes, signals, index, np.array([k]), target,
                                               safe_decel=st.driver.safe_decel_mps2)
            if not ok[0] and f.v_mps[k] <= st.driver.low_speed_merge_mps:
                ok = low_speed_gap_ok(f, lanes, signals, index, k, int(target[0]), st.driver)
            if ok[0]:
                st.prompt_action = ACTION_NONE
                start(k, int(target[0]), st.driver.lane_change_duration_s)
            elif time_s >= st.prompt_deadline_s:
                st.prompt_action = ACTION_NONE
                self._emit("lane_change_abandoned", (name,), "target lane never free enough", None)


def low_speed_gap_ok(f: Fleet, lanes: LaneTable, signals: list, index: LaneIndex, k: int,
                     target: int, driver: HumanDriverParams) -> np.ndarray:
    """A human's gap acceptance from low speed (see :class:`HumanDriverParams`): the
    lane-change rules of :func:`carma.sim.phases.target_lane_check` with a kinematic
    follower check.

    The new follower at ``v_f``, ``g`` behind, keeps its speed for its reaction time
    ``t_r`` and then brakes at ``b``; the host speeds up from ``v_h`` at its IDM
    acceleration ``a_h``.  The gap shrinks least-safely when the speeds meet:
    ``g - s0 - (v_f - v_h) t_r - (v_f - v_h)^2 / (2 (b + a_h)) >= 0`` (with the host's
    speed-up during ``t_r`` neglected, on the safe side) gives ``b_req``; accepted
    when ``b_req <= safe_decel_mps2``.  Returns a one-element bool array."""
    cand, tgt = np.array([k]), np.array([target])
    ok, a_c_new, _, foll, gap_f = target_lane_check(f, lanes, signals, index, cand, tgt,
                                                    safe_decel=math.inf)
    ok &= a_c_new >= -driver.safe_decel_mps2  # the new leader as MOBIL judges it
    if not ok[0] or foll[0] == NO_VEHICLE:
        return ok
    j = int(foll[0])
    dv = float(f.v_mps[j] - f.v_mps[k])
    room = float(gap_f[0]) - float(f.min_gap_m[j]) - max(dv, 0.0) * driver.merge_follower_reaction_s
    if dv <= 0.0:
        return np.array([room >= 0.0])
    if room <= 0.0:
        return np.array([False])
    b_req = dv * dv / (2.0 * room) - float(f.idm_accel_mps2[k])
    return np.array([b_req <= driver.safe_decel_mps2])
