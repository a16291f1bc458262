"""Guidance parameters (CARMA v2 GuidanceParams defaults), validated when loaded.

The guidance node validates its parameter mapping into :class:`GuidanceParams`
(unknown keys and out-of-range values are refused naming the key); the ``*_params``
methods build the typed settings of each component from it.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from carma.core.errors import ConfigError
from carma.core.vehicle import VehicleCharacteristics
from carma.guidance.acc import AccParams
from carma.guidance.arbitrator import DEFAULT_PRIORITY, ArbitratorParams, HorizonParams
from carma.guidance.planner import VehicleLimits
from carma.guidance.safety import GuardParams
from carma.guidance.tracking import TrackingParams
from carma.guidance.trajectory import VerificationLimits

REQUIRED_PLUGINS: tuple[str, ...] = ("Cruising", "RouteFollowing", "LaneChange")


def _pos(unit: str, help_: str = "", minimum: float = 1e-9) -> dict[str, Any]:
    return {"min": minimum, "unit": unit, "help": help_}


@dataclass
class GuidanceParams:
    """Every guidance setting; SI units, defaults from CARMA v2."""

    # plug-ins
    plugins: list[str] = field(default_factory=list, metadata={"help": "plug-ins to load; empty: every discovered one"})
    required_plugins: list[str] = field(default_factory=lambda: list(REQUIRED_PLUGINS))
    extra_plugins: dict[str, str] = field(
        default_factory=dict, metadata={"help": "name -> 'module:Class' added to the registry (unpackaged plug-ins)"}
    )
    priority: list[str] = field(default_factory=lambda: list(DEFAULT_PRIORITY))
    conflict_handler: str = field(default="Yield", metadata={"help": "plug-in notified of mobility conflicts"})
    default_plugin_active: bool = True
    plugin_params: dict[str, dict[str, Any]] = field(default_factory=dict)
    plugin_budget_s: float = field(default=0.1, metadata=_pos("s", "planning time budget per plug-in call"))
    sim_budget_scale: float = field(default=10.0, metadata={
        "min": 1.0, "help": "on a simulated clock every plug-in budget is this many times longer, so that a "
                            "loaded machine does not change a deterministic run"})
    # planning
    initial_horizon_m: float = field(default=50.0, metadata=_pos("m"))
    horizon_growth: float = field(default=1.25, metadata={"min": 1.0})
    horizon_shrink: float = field(default=0.5, metadata={"min": 1e-3, "max": 0.999})
    min_horizon_m: float = field(default=25.0, metadata=_pos("m"))
    max_horizon_m: float = field(default=2000.0, metadata=_pos("m"))
    min_horizon_time_s: float = field(default=10.0, metadata=_pos("s"))
    max_horizon_time_s: float = field(default=30.0, metadata=_pos("s"))
    max_planning_attempts: int = field(default=5, metadata={"min": 1})
    max_extension_m: float = field(default=1000.0, metadata=_pos("m", minimum=0.0))
    # limits: every default comes from the vehicle's characteristics (see with_vehicle)
    speed_cap_mps: float = field(default=34.0, metadata=_pos("m/s"))
    vehicle_limit_fraction: float = field(default=0.8, metadata={
        "min": 0.1, "max": 1.0,
        "help": "unset max_accel_mps2 / max_decel_mps2 are this fraction of the vehicle's max_accel_mps2 / "
                "comfort_decel_mps2"})
    max_accel_mps2: float = field(default=0.0, metadata=_pos(
        "m/s^2", "controller authority for plan-following commands; 0: vehicle_limit_fraction x the "
                 "vehicle's max_accel_mps2; never above it", 0.0))
    max_decel_mps2: float = field(default=0.0, metadata=_pos(
        "m/s^2", "braking authority for plan-following commands; 0: vehicle_limit_fraction x the "
                 "vehicle's comfort_decel_mps2; never above it", 0.0))
    planning_accel_fraction: float = field(default=0.8, metadata={
        "min": 0.1, "max": 1.0,
        "help": "maneuvers are planned at this fraction of max_accel/max_decel; the controller gets the "
                "full limits, so it has authority left to catch up with the plan after actuator lag"})
    speed_tolerance_mps: float = field(default=0.5, metadata=_pos("m/s", "allowed speed jump between maneuvers"))
    lane_change_duration_s: float = field(default=5.0, metadata=_pos("s"))
    min_lane_change_length_m: float = field(default=30.0, metadata=_pos("m", minimum=0.0))
    # execution and tracking
    executor_rate_hz: float = field(default=10.0, metadata={"min": 0.1, "max": 1000.0, "unit": "Hz"})
    command_lookahead_s: float = field(
        default=1.0, metadata=_pos("s", "command the planned speed this much later: about the actuator lag "
                                   "plus the low-level speed loop's time constant", 0.01))
    replan_fraction: float = field(default=0.75, metadata={"min": 0.01, "max": 1.0})
    max_speed_error_mps: float = field(default=3.0, metadata=_pos("m/s"))
    speed_error_duration_s: float = field(default=1.0, metadata=_pos("s", minimum=0.0))
    max_behind_m: float = field(default=20.0, metadata=_pos("m", minimum=0.0))
    # ACC inside every longitudinal maneuver
    acc_time_gap_s: float = field(default=1.2, metadata=_pos(
        "s", "time gap kept behind a leader (v2 used 0.5 s, which rear-ends a leader braking to a stop)"))
    acc_min_gap_m: float = field(default=5.0, metadata=_pos("m", minimum=0.0))
    acc_kp: float = field(default=-2.0, metadata={"max": 0.0, "unit": "(m/s)/s"})
    acc_ki: float = 0.0
    acc_kd: float = 0.1
    acc_max_accel_mps2: float = field(default=0.0, metadata=_pos(
        "m/s^2", "0: the vehicle's max_accel_mps2; never above it", 0.0))
    acc_max_decel_mps2: float = field(default=0.0, metadata=_pos(
        "m/s^2", "0: the vehicle's comfort_decel_mps2; never above it (the guard has full braking)", 0.0))
    # forward-collision guard (carma.guidance.safety; docs/SAFETY.md)
    guard_enabled: bool = field(default=True, metadata={"help": "check every command against what is ahead"})
    guard_reaction_s: float = field(default=0.3, metadata=_pos(
        "s", "sensing + command latency added to the vehicle's actuator_lag_s for the response time", 0.0))
    guard_standstill_m: float = field(default=2.0, metadata=_pos("m", "gap the guard keeps at worst", 0.0))
    guard_lateral_margin_m: float = field(default=0.3, metadata=_pos(
        "m", "objects whose side is this close to the host's path count as in its path", 0.0))
    guard_cut_in_horizon_s: float = field(default=1.5, metadata=_pos(
        "s", "an object moving across whose path overlaps the host's within this time is a cut-in", 0.0))
    guard_emergency_fraction: float = field(default=0.9, metadata={
        "min": 0.1, "max": 1.0,
        "help": "needed braking above this fraction of the vehicle's max_decel_mps2 is an emergency stop"})
    guard_cooperative_max_age_s: float = field(default=0.3, metadata=_pos(
        "s", "a plug-in's cooperative-following declaration (a platoon member's CACC) counts while the "
             "data it rests on are at most this old; 0: never (docs/SAFETY.md)", 0.0))
    guard_release_s: float = field(default=1.0, metadata=_pos(
        "s", "the guard releases after this long with no need to brake", 0.0))
    guard_object_accel_time_constant_s: float = field(default=0.6, metadata=_pos(
        "s", "time constant of the guard's filter on an object's acceleration (from its tracked speed): "
             "shorter sees a braking leader sooner and noise more", 0.0))
    guard_speed_gain_per_s: float = field(default=1.0, metadata=_pos(
        "1/s", "gain of the controller's speed loop: the guard commands speed - decel / gain"))
    takeover_on_intervention: bool = field(default=True, metadata={
        "help": "ask the operator to take control when the guard needs hard braking (see "
                "takeover_decel_fraction) or an emergency stop; false: only when guidance disengages after "
                "the stop"})
    takeover_decel_fraction: float = field(default=0.5, metadata={
        "min": 0.0, "max": 1.0, "help": "a BRAKE intervention asks for a take-over once the deceleration it "
                                        "needs exceeds this fraction of the vehicle's max_decel_mps2 (car: 4 m/s^2)"})
    capability_fault_disengage_s: float = field(default=3.0, metadata=_pos(
        "s", "after losing forward sensing or position while engaged, slow down this long, then disengage", 0.0))
    # wiring
    drivers_ready_at_start: bool = field(
        default=False, metadata={"help": "skip waiting for the DRIVERS_READY alert (no interface manager)"}
    )
    state_period_s: float = field(default=1.0, metadata=_pos("s"))
    service_timeout_s: float = field(default=1.0, metadata=_pos("s"))
    plugin_replan_min_interval_s: float = field(
        default=0.5, metadata=_pos("s", "at most one plug-in-requested replan this often", 0.0))
    # mobility
    mobility_enabled: bool = field(
        default=True, metadata={"help": "run the mobility router on the Message node's mobility topics"})
    mobility_request_timeout_s: float = field(
        default=1.5, metadata=_pos("s", "default wait for answers to an outgoing mobility request"))
    host_path_period_s: float = field(default=3.0, metadata=_pos("s", "MobilityPath re-broadcast period"))
    host_path_tolerance_m: float = field(
        default=2.0, metadata=_pos("m", "predict the shared host path again when the host is this far from it"))

    def __post_init__(self) -> None:
        if self.min_horizon_m > self.initial_horizon_m or self.initial_horizon_m > self.max_horizon_m:
            raise ValueError("need min_horizon_m <= initial_horizon_m <= max_horizon_m")
        if self.min_horizon_time_s > self.max_horizon_time_s:
            raise ValueError("need min_horizon_time_s <= max_horizon_time_s")
        if len(set(self.priority)) != len(self.priority):
            raise ValueError(f"priority lists a plug-in twice: {self.priority}")
        for key in ("acc_ki", "acc_kd"):
            if not math.isfinite(getattr(self, key)):
                raise ValueError(f"{key} must be finite")
        for name, target in self.extra_plugins.items():
            if ":" not in target:
                raise ValueError(f"extra_plugins.{name}: {target!r} is not 'module:Class'")

    # -- the vehicle ------------------------------------------------------------------
    def with_vehicle(self, vehicle: VehicleCharacteristics, source: str = "guidance",
                     origins: Mapping[str, str] | None = None, prefix: str = "") -> GuidanceParams:
        """These settings with every unset (0) limit taken from ``vehicle``; raises ConfigError
        (naming the key, the layer that set it and the vehicle's value) for a limit above the
        vehicle's."""
        origins = origins or {}
        changes: dict[str, float] = {}
        bounds = (("max_accel_mps2", "max_accel_mps2", self.vehicle_limit_fraction),
                  ("max_decel_mps2", "comfort_decel_mps2", self.vehicle_limit_fraction),
                  ("acc_max_accel_mps2", "max_accel_mps2", 1.0),
                  ("acc_max_decel_mps2", "comfort_decel_mps2", 1.0))
        for key, vehicle_key, fraction in bounds:
            value = getattr(self, key)
            ceiling = float(getattr(vehicle, vehicle_key))
            if not value:
                changes[key] = fraction * ceiling
            elif value > ceiling + 1e-9:
                dotted = f"{prefix}.{key}" if prefix else key
                where = origins.get(dotted, source)
                raise ConfigError(f"{where}: key '{dotted}': {value:g} m/s^2 exceeds the vehicle's "
                                  f"{vehicle_key} {ceiling:g} m/s^2")
        return dataclasses.replace(self, **changes) if changes else self

    def _limit(self, key: str) -> float:
        value = getattr(self, key)
        if not value:  # not resolved against a vehicle: the reference car
            return getattr(self.with_vehicle(VehicleCharacteristics()), key)
        return float(value)

    @property
    def accel_limit_mps2(self) -> float:
        """The resolved ``max_accel_mps2`` [m/s^2]."""
        return self._limit("max_accel_mps2")

    @property
    def decel_limit_mps2(self) -> float:
        """The resolved ``max_decel_mps2`` [m/s^2]."""
        return self._limit("max_decel_mps2")

    def guard_params(self, vehicle: VehicleCharacteristics) -> GuardParams:
        """Settings of the forward-collision guard for ``vehicle``."""
        return GuardParams(
            response_time_s=vehicle.actuator_lag_s + self.guard_reaction_s,
            actuator_lag_s=vehicle.actuator_lag_s,
            comfort_decel_mps2=vehicle.comfort_decel_mps2,
            max_decel_mps2=vehicle.max_decel_mps2,
            max_accel_mps2=vehicle.max_accel_mps2,
            host_width_m=vehicle.width_m,
            standstill_m=self.guard_standstill_m,
            lateral_margin_m=self.guard_lateral_margin_m,
            cut_in_horizon_s=self.guard_cut_in_horizon_s,
            emergency_fraction=self.guard_emergency_fraction,
            release_s=self.guard_release_s,
            speed_gain_per_s=self.guard_speed_gain_per_s,
            object_accel_time_constant_s=self.guard_object_accel_time_constant_s,
        )

    # -- component settings --------------------------------------------------------
    def vehicle_limits(self, vehicle: VehicleCharacteristics | None = None) -> VehicleLimits:
        """Limits for the maneuver planner (the actuator lag is ``vehicle``'s, default the
        reference car's)."""
        vehicle = vehicle if vehicle is not None else VehicleCharacteristics()
        return VehicleLimits(
            actuator_lag_s=vehicle.actuator_lag_s,
            max_accel_mps2=self.accel_limit_mps2 * self.planning_accel_fraction,
            max_decel_mps2=self.decel_limit_mps2 * self.planning_accel_fraction,
            speed_cap_mps=self.speed_cap_mps,
            lane_change_duration_s=self.lane_change_duration_s,
            min_lane_change_length_m=self.min_lane_change_length_m,
        )

    def acc_params(self) -> AccParams:
        """Settings of the ACC override."""
        return AccParams(
            time_gap_s=self.acc_time_gap_s,
            min_gap_m=self.acc_min_gap_m,
            kp=self.acc_kp,
            ki=self.acc_ki,
            kd=self.acc_kd,
            max_accel_mps2=self._limit("acc_max_accel_mps2"),
            max_decel_mps2=self._limit("acc_max_decel_mps2"),
        )

    def arbitrator_params(self) -> ArbitratorParams:
        """Settings of the arbitrator (horizon and verification limits included)."""
        return ArbitratorParams(
            priority=tuple(self.priority),
            max_planning_attempts=self.max_planning_attempts,
            plugin_budget_s=self.plugin_budget_s,
            horizon=HorizonParams(
                initial_m=self.initial_horizon_m,
                growth=self.horizon_growth,
                shrink=self.horizon_shrink,
                min_m=self.min_horizon_m,
                max_m=self.max_horizon_m,
                min_time_s=self.min_horizon_time_s,
                max_time_s=self.max_horizon_time_s,
            ),
            limits=VerificationLimits(
                speed_cap_mps=self.speed_cap_mps,
                max_accel_mps2=self.accel_limit_mps2,
                max_decel_mps2=self.decel_limit_mps2,
                speed_tolerance_mps=self.speed_tolerance_mps,
            ),
            max_extension_m=self.max_extension_m,
        )

    def tracking_params(self) -> TrackingParams:
        """Settings of tracking."""
        return TrackingParams(
            replan_fraction=self.replan_fraction,
            max_speed_error_mps=self.max_speed_error_mps,
            error_duration_s=self.speed_error_duration_s,
            max_behind_m=self.max_behind_m,
        )


__all__ = ["REQUIRED_PLUGINS", "GuidanceParams"]
