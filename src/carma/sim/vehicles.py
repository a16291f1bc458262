"""Vehicle descriptions: the longitudinal plant, the simulated human driver, spawns and flows.

The plant is longitudinal with a first-order actuator lag: the commanded acceleration
``a_cmd`` (already clipped to ``[-max_decel_mps2, max_accel_mps2]``) reaches the wheels as::

    a(t + dt) = a(t) + (a_cmd - a(t)) * (1 - exp(-dt / tau))       (exact for constant a_cmd)

then limited to ``jerk_limit_mps3``; speed never goes negative (the vehicle holds at rest).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from carma.sim.errors import InvalidValueError
from carma.sim.traffic import IdmParams, MobilParams

__all__ = [
    "VehicleDynamics",
    "HumanDriverParams",
    "VehicleSpawn",
    "FlowSpec",
    "InitialTraffic",
    "KIND_TRAFFIC",
    "KIND_HUMAN",
    "KIND_CARMA",
]

KIND_TRAFFIC = 0  # anonymous non-connected traffic from flows or initial fill (IDM + MOBIL)
KIND_HUMAN = 1  # a named non-connected vehicle (IDM, MOBIL if enabled, scripted disturbances)
KIND_CARMA = 2  # a CARMA vehicle: simulated human + robotic longitudinal controller


def _positive(where: str, **values: float) -> None:
    for name, value in values.items():
        if not (isinstance(value, (int, float)) and value > 0.0 and math.isfinite(value)):
            raise InvalidValueError(f"{where}.{name} must be a positive number, got {value!r}")


@dataclass(frozen=True, slots=True)
class VehicleDynamics:
    """The longitudinal plant and body of one vehicle."""

    length_m: float = 4.8
    width_m: float = 1.9
    max_accel_mps2: float = 2.5
    max_decel_mps2: float = 7.5
    jerk_limit_mps3: float = math.inf
    actuator_lag_s: float = 0.5  # tau; 0 = commanded acceleration applied at once
    speed_gain_per_s: float = 1.0  # low-level speed controller, MODE_SPEED
    command_timeout_s: float = 0.5  # robotic commands older than this release the pedals

    def __post_init__(self) -> None:
        _positive("vehicle", length_m=self.length_m, width_m=self.width_m,
                  max_accel_mps2=self.max_accel_mps2, max_decel_mps2=self.max_decel_mps2,
                  speed_gain_per_s=self.speed_gain_per_s,
                  command_timeout_s=self.command_timeout_s)
        if not self.jerk_limit_mps3 > 0.0:
            raise InvalidValueError(f"vehicle.jerk_limit_mps3 must be positive, got {self.jerk_limit_mps3}")
        if not (self.actuator_lag_s >= 0.0 and math.isfinite(self.actuator_lag_s)):
            raise InvalidValueError(f"vehicle.actuator_lag_s must be >= 0, got {self.actuator_lag_s}")


@dataclass(frozen=True, slots=True)
class HumanDriverParams:
    """The simulated human driver of a CARMA vehicle (or of a named vehicle).

    Drives longitudinally with IDM when the robotic controller is not engaged, performs
    prompted lane changes after ``reaction_time_s`` (+ ``U(0, reaction_jitter_s)``) once the
    target lane is free enough (MOBIL safety criterion), and gives up after
    ``prompt_timeout_s``.  At or below ``low_speed_merge_mps`` (merging from a crawl or a
    stop at a lane end) the human judges the gap as people do, kinematically: it goes
    when the new follower, reacting after ``merge_follower_reaction_s`` and while the host
    speeds up at its own IDM acceleration, needs no harder braking than
    ``safe_decel_mps2`` to stay ``idm.min_gap_m`` behind (IDM's desired-gap term, which
    asks for a full time headway at the follower's speed, refuses every gap from a stop).  With ``override_ttc_s`` set, the driver taps the brake (which
    disengages the robotic controller) when time-to-collision under robotic control falls
    below it.
    """

    idm: IdmParams = field(default_factory=IdmParams)
    desired_speed_mps: float | None = None  # None: the lane's speed limit
    reaction_time_s: float = 1.0
    reaction_jitter_s: float = 0.5
    lane_change_duration_s: float = 4.0
    safe_decel_mps2: float = 3.0
    prompt_timeout_s: float = 30.0
    override_ttc_s: float | None = None
    brake_tap_decel_mps2: float = 1.0
    brake_tap_duration_s: float = 0.5
    takeover_reaction_s: float = 1.2  # from a take-over request to the driver's foot on the brake
    low_speed_merge_mps: float = 15.0  # at or below this speed a prompted change uses the kinematic gap check
    merge_follower_reaction_s: float = 1.0  # the new follower's reaction in that check

    def __post_init__(self) -> None:
        if not (math.isfinite(self.takeover_reaction_s) and self.takeover_reaction_s >= 0.0):
            raise InvalidValueError(f"driver.takeover_reaction_s must be >= 0, got {self.takeover_reaction_s!r}")
        _positive("driver", lane_change_duration_s=self.lane_change_duration_s,
                  safe_decel_mps2=self.safe_decel_mps2, prompt_timeout_s=self.prompt_timeout_s,
                  brake_tap_duration_s=self.brake_tap_duration_s)
        if self.low_speed_merge_mps < 0.0 or self.merge_follower_reaction_s < 0.0:
            raise InvalidValueError("driver.low_speed_merge_mps and merge_follower_reaction_s must be >= 0")
        if self.reaction_time_s < 0.0 or self.reaction_jitter_s < 0.0:
            raise InvalidValueError("driver.reaction_time_s and reaction_jitter_s must be >= 0")
        if self.desired_speed_mps is not None:
            _positive("driver", desired_speed_mps=self.desired_speed_mps)
        if self.override_ttc_s is not None:
            _positive("driver", override_ttc_s=self.override_ttc_s)


@dataclass(frozen=True, slots=True)
class VehicleSpawn:
    """A vehicle placed in the world: who it is, where (lane, front-bumper ``s_m``) and how fast."""

    vehicle_id: str
    kind: int
    lane: int
    s_m: float
    speed_mps: float
    dynamics: VehicleDynamics = field(default_factory=VehicleDynamics)
    driver: HumanDriverParams = field(default_factory=HumanDriverParams)
    mobil: MobilParams | None = None  # None: never changes lanes on its own
    desired_speed_factor: float = 1.0  # traffic: desired speed = factor * speed limit
    acc_switch_on: bool = True

    def __post_init__(self) -> None:
        if not self.vehicle_id or "/" in self.vehicle_id:
            raise InvalidValueError(f"vehicle id {self.vehicle_id!r} must be non-empty without '/'")
        if self.kind not in (KIND_TRAFFIC, KIND_HUMAN, KIND_CARMA):
            raise InvalidValueError(f"vehicle {self.vehicle_id}: unknown kind {self.kind}")
        if self.speed_mps < 0.0:
            raise InvalidValueError(f"vehicle {self.vehicle_id}: speed_mps must be >= 0")


@dataclass(frozen=True, slots=True)
class FlowSpec:
    """Poisson entry of traffic into one lane at its start."""

    lane: int
    rate_vph: float
    entry_speed_mps: float
    desired_speed_factor_mean: float = 1.0
    desired_speed_factor_std: float = 0.1
    dynamics: VehicleDynamics = field(
        default_factory=lambda: VehicleDynamics(actuator_lag_s=0.0, max_decel_mps2=9.0))
    idm: IdmParams = field(default_factory=IdmParams)
    mobil: MobilParams | None = field(default_factory=MobilParams)

    def __post_init__(self) -> None:
        _positive("flow", rate_vph=self.rate_vph)
        if self.entry_speed_mps < 0.0 or self.desired_speed_factor_std < 0.0:
            raise InvalidValueError("flow.entry_speed_mps and desired_speed_factor_std must be >= 0")


@dataclass(frozen=True, slots=True)
class InitialTraffic:
    """Traffic placed at the start: ``vehicles_per_km`` in each listed lane (all when empty)."""

    vehicles_per_km: float
    speed_mps: float
    lanes: tuple[int, ...] = ()
    desired_speed_factor_mean: float = 1.0
    desired_speed_factor_std: float = 0.1
    dynamics: VehicleDynamics = field(
        default_factory=lambda: VehicleDynamics(actuator_lag_s=0.0, max_decel_mps2=9.0))
    idm: IdmParams = field(default_factory=IdmParams)
    mobil: MobilParams | None = field(default_factory=MobilParams)

    def __post_init__(self) -> None:
        _positive("initial_traffic", vehicles_per_km=self.vehicles_per_km)
        if self.speed_mps < 0.0:
            raise InvalidValueError("initial_traffic.speed_mps must be >= 0")
