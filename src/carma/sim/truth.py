"""What the world reports: ground truth of vehicles, of other road users around a host,
and of signal groups (the values behind SimVehicleTruth, SimObject and SimSignalGroup)."""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["VehicleTruth", "ObjectTruth", "SignalGroupState"]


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
    """One signal group of an intersection now: its state, the time to its next change,
    the road lanes it controls and its stop line along the road."""

    intersection_id: int
    group_id: int
    state: int
    time_to_change_s: float
    lanes: tuple[int, ...]
    stop_line_m: float
