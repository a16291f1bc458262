"""The Platooning plug-in's parameters (``guidance.plugin_params.Platooning``)."""

from __future__ import annotations

from dataclasses import dataclass, field

__all__ = ["PlatooningParams"]

_POSITIVE = 1e-9


@dataclass(frozen=True)
class PlatooningParams:
    """Platooning's parameters (``guidance.plugin_params.Platooning``), validated by the plug-in
    manager; docs/PLATOONING.md explains the control and negotiation ones."""

    #: Time gap of the gap policy [s] (docs/PLATOONING.md: stable down to 0.45 s at lag 0.5 s).
    time_gap_s: float = field(default=0.6, metadata={"min": 0.1, "max": 5.0, "unit": "s"})
    #: Gap at standstill [m].
    standstill_m: float = field(default=2.0, metadata={"min": 0.0, "unit": "m"})
    #: Which member a follower tracks: LF, PF or APF (CARMA v2).
    leader_mode: str = field(default="PF", metadata={"choices": ("LF", "PF", "APF")})
    #: Maximum platoon size (CARMA v2: 10).
    max_platoon_size: int = field(default=10, metadata={"min": 2, "max": 32})
    #: CACC gains (Ploeg) and the lead filter on the sent acceleration.
    kp_per_s2: float = field(default=0.2, metadata={"min": _POSITIVE, "unit": "1/s^2"})
    kd_per_s: float = field(default=0.7, metadata={"min": _POSITIVE, "unit": "1/s"})
    ff_lead_s: float = field(default=0.4, metadata={"min": 0.0, "unit": "s"})
    ff_lag_s: float = field(default=0.2, metadata={"min": _POSITIVE, "unit": "s"})
    #: Limits of the commanded acceleration [m/s^2] (CARMA v2: 2.5).
    max_accel_mps2: float = field(default=2.5, metadata={"min": _POSITIVE, "unit": "m/s^2"})
    max_decel_mps2: float = field(default=2.5, metadata={"min": _POSITIVE, "unit": "m/s^2"})
    #: Platoon data older than this are stale: the follower falls back to ACC [s]
    #: (seven STATUS periods; at 20 % loss seven losses in a row come once in 80,000 periods).
    max_data_age_s: float = field(default=0.7, metadata={"min": 0.05, "unit": "s"})
    #: Data older than this (a STATUS lost) are bridged by predicting the followed vehicle's
    #: acceleration from the STATUS of the vehicle it follows [s].
    predict_after_s: float = field(default=0.15, metadata={"min": 0.0, "unit": "s"})
    #: The controller's speed-loop gain the law converts accelerations with [1/s].
    speed_gain_per_s: float = field(default=1.0, metadata={"min": _POSITIVE, "unit": "1/s"})
    #: Approach: at most this much faster than the vehicle followed [m/s], at this acceleration.
    closing_speed_mps: float = field(default=3.0, metadata={"min": _POSITIVE, "unit": "m/s"})
    closing_accel_mps2: float = field(default=1.5, metadata={"min": _POSITIVE, "unit": "m/s^2"})
    #: Fresh data needed this long before a fallback ends [s].
    rejoin_fresh_s: float = field(default=1.0, metadata={"min": _POSITIVE, "unit": "s"})
    #: Join rules (CARMA v2): gap under this distance or this time gap.
    max_join_gap_m: float = field(default=90.0, metadata={"min": _POSITIVE, "unit": "m"})
    max_join_time_gap_s: float = field(default=15.0, metadata={"min": _POSITIVE, "unit": "s"})
    #: Negotiation timeout (CARMA v2: 5 s).
    negotiation_timeout_s: float = field(default=5.0, metadata={"min": _POSITIVE, "unit": "s"})
    #: A candidate that is not within ``join_gap_m`` of the rear after this gives up [s].
    join_completion_timeout_s: float = field(default=25.0, metadata={"min": _POSITIVE, "unit": "s"})
    #: A member unheard this long is lost (CARMA v2: 3 STATUS periods, 0.3 s; here 1 s, so
    #: that the 0.7 s data-age fallback acts first and 20 % loss does not split platoons:
    #: three losses in a row happen every 0.8 % of periods there) [s].
    member_timeout_s: float = field(default=1.0, metadata={"min": 0.1, "unit": "s"})
    #: A candidate becomes a follower within this gap of the platoon's rear [m].
    join_gap_m: float = field(default=50.0, metadata={"min": _POSITIVE, "unit": "m"})
    #: Radar and V2X gaps further apart than this mean another vehicle is in the gap [m].
    cut_in_tolerance_m: float = field(default=6.0, metadata={"min": _POSITIVE, "unit": "m"})
    #: Body length assumed for members (INFO's platoon length, gaps from V2X) [m].
    vehicle_length_m: float = field(default=4.8, metadata={"min": _POSITIVE, "unit": "m"})

    def __post_init__(self) -> None:
        # a member must fall back to ACC before its predecessor is dropped from the roster
        if not self.predict_after_s < self.max_data_age_s < self.member_timeout_s:
            raise ValueError(f"need predict_after_s < max_data_age_s < member_timeout_s, got {self.predict_after_s}, "
                             f"{self.max_data_age_s} and {self.member_timeout_s} s")
