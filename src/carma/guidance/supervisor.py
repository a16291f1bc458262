"""Safety supervision around the planning cycle: the forward-collision guard and capabilities.

:class:`SafetySupervisor` sits between the cycle's commands and the controller
(docs/SAFETY.md): every longitudinal command, and the lack of one while ENGAGED, passes
the :class:`~carma.guidance.safety.ForwardCollisionGuard`.  BRAKE and EMERGENCY_STOP
raise a WARNING and ask the operator to take control; an emergency stop that has stopped
the host, or a collision, disengages (a collision also blocks engaging again).

Capabilities (the interface manager's SystemCapability): losing position, forward sensing
or longitudinal control while engaged raises a WARNING, asks for take-over, slows the host
at comfort braking and disengages after ``capability_fault_disengage_s`` (or once
stopped); losing lateral control asks for take-over and holds the lane.

What it does to the outside world goes through :class:`SafetyActions` (the node), in the
order the checks happen.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any, Protocol

from carma.core.vehicle import VehicleCharacteristics
from carma.guidance.engagement import capability_problem
from carma.guidance.executor import ExecutorOutput
from carma.guidance.maneuvers import LongitudinalCommand
from carma.guidance.params import GuidanceParams
from carma.guidance.plugins.services import AlertLevel, RoadwayObject, VehicleState
from carma.guidance.safety import (
    ForwardCollisionGuard,
    GuardDecision,
    GuardInput,
    GuardObject,
    InterventionLevel,
)

__all__ = ["SafetyActions", "SafetyCallbacks", "SafetySupervisor", "guard_objects"]

#: Below this speed [m/s] a host with a lost capability counts as stopped: disengage.
_STOPPED_MPS = 0.2


class SafetyActions(Protocol):
    """What the supervisor asks of the node."""

    def intervention(self, decision: GuardDecision, host_speed_mps: float) -> None:
        """Publish a SafetyIntervention for ``decision`` (its level changed)."""
        ...

    def alert(self, level: AlertLevel, text: str) -> None:
        """Raise a SystemAlert."""
        ...

    def warn(self, text: str) -> None:
        """Log a warning."""
        ...

    def note(self, text: str) -> None:
        """Set guidance's status message."""
        ...

    def takeover(self, text: str) -> None:
        """Ask the operator to take control (an ACK_REQUIRED instruction), then publish the state."""
        ...

    def disengage(self) -> None:
        """Disengage guidance (the guidance state machine's DISENGAGE)."""
        ...


@dataclass(frozen=True)
class SafetyCallbacks:
    """:class:`SafetyActions` as plain callables (what the node wires in)."""

    intervention: Callable[[GuardDecision, float], None]
    alert: Callable[[AlertLevel, str], None]
    warn: Callable[[str], None]
    note: Callable[[str], None]
    takeover: Callable[[str], None]
    disengage: Callable[[], None]


def guard_objects(vehicle: VehicleState, objects: Sequence[RoadwayObject]) -> tuple[GuardObject, ...]:
    """The objects the forward guard watches: those not behind the host."""
    host = vehicle.downtrack_m
    out = []
    for o in objects:
        if o.downtrack_m <= host - 0.5 * o.length_m:
            continue  # behind the host: not the forward guard's business
        gap = o.gap_m if o.gap_m is not None else o.downtrack_m - host
        out.append(GuardObject(o.id, gap, o.speed_mps, o.lane_index, o.crosstrack_m, o.width_m,
                               o.crosstrack_speed_mps))
    return tuple(out)


class SafetySupervisor:
    """The guard and the capability model between guidance's plan and its controller."""

    def __init__(self, params: GuidanceParams, vehicle: VehicleCharacteristics, actions: SafetyActions) -> None:
        self.params = params
        self.characteristics = vehicle
        self.guard = ForwardCollisionGuard(params.guard_params(vehicle))
        self._actions = actions
        self.last_decision: GuardDecision | None = None
        self.safety_interventions = 0
        self.takeover_requested = False
        self.collision_blocker = ""
        # capabilities: unknown until the interface manager reports (present if drivers_ready_at_start)
        self.capabilities: Any = None
        self.capability_fault_since_s: float | None = None
        self.capability_fault = ""
        self._lateral_takeover_sent = False
        # cooperative following declared by a plug-in: (BSM id of the vehicle followed, the
        # time its data were measured)
        self._cooperative: tuple[str, float] | None = None

    # ------------------------------------------------------------------ engagement
    def engaged(self) -> None:
        """Guidance engaged: a fresh guard, no take-over pending, no capability fault running."""
        self.guard.reset()
        self.last_decision = None
        self.takeover_requested = False
        self.capability_fault_since_s = None

    def capability_problem(self) -> str:
        """Why the vehicle cannot drive automated now ("" when it can)."""
        return capability_problem(self.capabilities, self.params.drivers_ready_at_start)

    def request_takeover(self, text: str) -> None:
        """Ask the operator to take control (once until guidance engages again)."""
        self.takeover_requested = True
        self._actions.takeover(text)

    def _disengage(self, message: str) -> None:
        self._actions.note(message)
        self._actions.warn(message)
        if not self.takeover_requested:
            self.request_takeover(f"{message}: take control")
        self._actions.disengage()

    # ------------------------------------------------------------------ capabilities
    def on_capabilities(self, capabilities: Any, now: float, engaged: bool) -> None:
        """A SystemCapability report (``engaged``: guidance is ENGAGED)."""
        self.capabilities = capabilities
        problem = self.capability_problem()
        if problem and engaged and self.capability_fault_since_s is None:
            self.capability_fault_since_s = now
            self.capability_fault = problem
            message = f"capability lost while engaged: {problem}"
            self._actions.note(message)
            self._actions.warn(message)
            self._actions.alert(AlertLevel.WARNING, f"guidance: {message}")
            self.request_takeover(f"{problem}: slowing down, take control")
        elif not problem:
            self.capability_fault_since_s = None
            self.capability_fault = ""
        lateral_ok = bool(capabilities.lat_control)
        if not lateral_ok and engaged and not self._lateral_takeover_sent:
            self._lateral_takeover_sent = True
            self._actions.alert(AlertLevel.WARNING, "guidance: lateral control lost; keeping the lane")
            self.request_takeover("Lateral control lost: keeping the lane, take control")
        elif lateral_ok:
            self._lateral_takeover_sent = False

    def _capability_limited(self, now: float, speed_mps: float,
                            command: LongitudinalCommand | None) -> LongitudinalCommand | None:
        """While a critical capability is lost: comfort braking, then disengage."""
        since = self.capability_fault_since_s
        if since is None:
            return command
        p = self.params
        if now - since >= p.capability_fault_disengage_s or speed_mps <= _STOPPED_MPS:
            self._disengage(f"guidance disengaged: {self.capability_fault}")
            return command
        decel = self.characteristics.comfort_decel_mps2
        target = max(speed_mps - 2.0 * decel / p.guard_speed_gain_per_s, 0.0)
        if command is not None and command.speed_mps <= target:
            return command
        accel = command.max_accel_mps2 if command is not None else p.accel_limit_mps2
        return LongitudinalCommand(target, accel, False, decel)

    # ------------------------------------------------------------------ the guard
    def declare_cooperative(self, bsm_id: str, data_stamp_s: float) -> None:
        """A plug-in follows the vehicle with BSM id ``bsm_id`` cooperatively on data measured
        at ``data_stamp_s`` (its CACC feeds that vehicle's sent acceleration forward).  The
        guard treats that object with the cooperative envelope while the data are at most
        ``guard_cooperative_max_age_s`` old; an empty id withdraws the declaration."""
        self._cooperative = (bsm_id.upper(), float(data_stamp_s)) if bsm_id else None

    def cooperative_ids(self, now: float, objects: Sequence[RoadwayObject]) -> frozenset[int]:
        """Ids of the objects the declared cooperative following covers at ``now`` (empty
        once its data are older than ``guard_cooperative_max_age_s``)."""
        declared = self._cooperative
        max_age = self.params.guard_cooperative_max_age_s
        if declared is None or max_age <= 0.0:
            return frozenset()
        bsm, stamp = declared
        if not -0.05 <= now - stamp <= max_age + 1e-9:
            return frozenset()
        return frozenset(o.id for o in objects if o.bsm_id and o.bsm_id.upper() == bsm)

    def guarded(self, now: float, out: ExecutorOutput | None, vehicle: VehicleState,
                objects: Sequence[RoadwayObject]) -> GuardDecision | None:
        """Run the forward-collision guard on the cycle's command (None: guard disabled)."""
        p = self.params
        if not p.guard_enabled:
            return None
        command = out.longitudinal if out is not None else None
        command = self._capability_limited(now, vehicle.speed_mps, command)
        lanes = {vehicle.lane_index}
        if out is not None and out.lateral is not None:
            lanes.add(out.lateral.target_lane)
        decision = self.guard.step(GuardInput(
            now_s=now, host_speed_mps=vehicle.speed_mps, host_accel_mps2=vehicle.accel_mps2,
            host_crosstrack_m=vehicle.crosstrack_m, path_lanes=frozenset(lanes),
            objects=guard_objects(vehicle, objects), command=command,
            cooperative_ids=self.cooperative_ids(now, objects)))
        previous = self.last_decision.level if self.last_decision is not None else InterventionLevel.NONE
        self.last_decision = decision
        if decision.level != previous:
            self._on_level_change(previous, decision, vehicle.speed_mps)
        if (p.takeover_on_intervention and not self.takeover_requested
                and decision.level >= InterventionLevel.BRAKE
                and (decision.level >= InterventionLevel.EMERGENCY_STOP
                     or decision.needed_decel_mps2 > p.takeover_decel_fraction * self.characteristics.max_decel_mps2)):
            self.request_takeover(f"Forward collision warning ({decision.level.name}): take control")
        if decision.level is InterventionLevel.COLLISION:
            self.collision_blocker = f"collision: {decision.reason}"
            self._disengage(f"guidance disengaged after a collision ({decision.reason})")
        elif decision.level is InterventionLevel.EMERGENCY_STOP and decision.stopped:
            self._disengage(f"guidance disengaged after an emergency stop ({decision.reason})")
        return decision

    def _on_level_change(self, previous: InterventionLevel, decision: GuardDecision, speed_mps: float) -> None:
        level = decision.level
        if previous is InterventionLevel.NONE and level > InterventionLevel.NONE:
            self.safety_interventions += 1
        self._actions.intervention(decision, speed_mps)
        if level > previous and level >= InterventionLevel.BRAKE:
            self._actions.warn(f"forward-collision guard: {decision.reason}")
            self._actions.alert(AlertLevel.WARNING, f"forward-collision guard: {decision.reason}")
