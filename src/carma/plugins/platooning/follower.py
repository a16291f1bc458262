"""What a platoon member runs behind the vehicle it follows: CACC, closing, or ACC fallback.

:class:`FollowerController` wraps two :class:`~carma.plugins.platooning.control.CaccLaw`
instances in three modes (pure; time comes in as ``now_s``):

* ``CACC`` -- the string-stable law of docs/PLATOONING.md at the platoon's time gap;
* ``CLOSING`` -- the same law with a narrow speed window (``closing_speed_mps`` above the
  followed vehicle's commanded speed) and a gentle acceleration limit, used while the gap
  is more than ``closing_enter_m`` too long: a candidate approaching the platoon's rear,
  a member rejoining after a fallback, or a member behind a departed one.  The full law
  would ask for its 2.5 m/s^2 limit on a 20 m error; closing keeps it a manoeuvre a
  passenger accepts.  It returns to ``CACC`` once the error is under ``closing_exit_m``;
* ``FALLBACK`` -- the followed vehicle's data are stale (missing, older than
  ``max_data_age_s``) or the radar sees something else in the gap (a cut-in).  The member
  then hands the command back to the platform's ACC at its radar-safe time gap (1.2 s by
  default, string stable without V2X): the command asks for the cruise speed and the
  maneuver applies the ACC override, which opens the gap.  The member returns (through
  ``CLOSING``) only after the data have been fresh and the radar consistent for
  ``rejoin_fresh_s``.

None of this is collision avoidance: the forward-collision guard runs under every
command the member sends.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass, field, replace

from carma.plugins.platooning.control import (
    CaccInputs,
    CaccLaw,
    CaccParams,
    GapPolicy,
    PlatoonControlError,
    PredecessorData,
)

__all__ = ["FollowMode", "FollowerConfig", "FollowerCommand", "FollowerController"]


class FollowMode(enum.Enum):
    CACC = "cacc"
    CLOSING = "closing"
    FALLBACK = "fallback"


@dataclass(frozen=True, slots=True)
class FollowerConfig:
    """The follower's settings (defaults analysed in docs/PLATOONING.md)."""

    policy: GapPolicy = field(default_factory=GapPolicy)
    cacc: CaccParams = field(default_factory=CaccParams)
    #: CLOSING: at most this much faster than the followed vehicle's commanded speed [m/s].
    closing_speed_mps: float = 3.0
    #: CLOSING: acceleration limit [m/s^2].
    closing_accel_mps2: float = 1.5
    #: Spacing error above which the member closes instead of running the full law [m]
    #: (a disturbance the guard had to help with can leave 5-10 m: the full law takes those).
    closing_enter_m: float = 15.0
    #: Spacing error under which closing hands over to the full law [m].
    closing_exit_m: float = 1.0
    #: Data must be fresh (and the radar consistent) this long before a fallback ends [s].
    rejoin_fresh_s: float = 1.0

    def __post_init__(self) -> None:
        for name in ("closing_speed_mps", "closing_accel_mps2", "closing_enter_m", "rejoin_fresh_s"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise PlatoonControlError(f"follower config: {name} must be > 0, got {value!r}")
        if not (math.isfinite(self.closing_exit_m) and 0.0 <= self.closing_exit_m < self.closing_enter_m):
            raise PlatoonControlError(f"follower config: need 0 <= closing_exit_m < closing_enter_m, got "
                                      f"{self.closing_exit_m!r} and {self.closing_enter_m!r}")

    def closing_params(self) -> CaccParams:
        return replace(self.cacc, speed_window_mps=self.closing_speed_mps,
                       max_accel_mps2=min(self.closing_accel_mps2, self.cacc.max_accel_mps2))


@dataclass(frozen=True, slots=True)
class FollowerCommand:
    """One cycle's result.  ``uses_acc``: the command is the cruise speed and the platform's
    ACC must apply (FALLBACK); otherwise ``speed_mps`` is the law's command and
    ``accel_mps2`` the acceleration it sends in STATUS."""

    mode: FollowMode
    speed_mps: float
    max_accel_mps2: float
    max_decel_mps2: float
    accel_mps2: float | None
    uses_acc: bool
    spacing_error_m: float
    desired_gap_m: float
    gap_m: float
    data_age_s: float | None
    reason: str = ""


class FollowerController:
    """Mode logic around the CACC law (module docstring).  One per platooning vehicle."""

    def __init__(self, config: FollowerConfig | None = None) -> None:
        self.config = config if config is not None else FollowerConfig()
        self._law = CaccLaw(self.config.policy, self.config.cacc)
        self._closing = CaccLaw(self.config.policy, self.config.closing_params())
        self.reset()

    def reset(self) -> None:
        """Forget the mode and the laws' state (the host stopped following)."""
        self.mode: FollowMode | None = None
        self._law.reset()
        self._closing.reset()
        self._fresh_since_s: float | None = None
        #: Why the last fallback started ("" when not in fallback).
        self.fallback_reason = ""

    @property
    def policy(self) -> GapPolicy:
        return self.config.policy

    def step(self, now_s: float, speed_mps: float, accel_mps2: float, gap_m: float,
             predecessor: PredecessorData | None, cruise_speed_mps: float, *,
             gap_rate_mps: float | None = None, gaps: int = 1, radar_consistent: bool = True,
             upstream: PredecessorData | None = None) -> FollowerCommand:
        """Advance to ``now_s``: the command for the vehicle ``gaps`` ahead at ``gap_m``.

        ``predecessor``: the followed vehicle's latest platoon data (None: none);
        ``upstream``: those of the vehicle it follows itself (bridges its lost messages);
        ``radar_consistent`` False when the radar's nearest object ahead is not the vehicle
        the data describe (a cut-in); ``cruise_speed_mps`` is what the member asks the ACC
        for in FALLBACK (the route's limit).
        """
        cfg = self.config
        p = cfg.cacc
        age = None if predecessor is None else now_s - predecessor.stamp_s
        fresh = age is not None and -0.05 <= age <= p.max_data_age_s + 1e-9
        usable = fresh and radar_consistent
        desired = cfg.policy.desired_gap_m(speed_mps, gaps)
        error = gap_m - desired
        if not usable:
            reason = ("no data from the vehicle followed" if predecessor is None else
                      f"data {age:.2f} s old" if not fresh else "radar sees another vehicle in the gap")
            self._fresh_since_s = None
            if self.mode is not FollowMode.FALLBACK:
                self.mode = FollowMode.FALLBACK
                self.fallback_reason = reason
                self._law.reset()
                self._closing.reset()
            return FollowerCommand(FollowMode.FALLBACK, max(cruise_speed_mps, 0.0), p.max_accel_mps2,
                                   p.max_decel_mps2, None, True, error, desired, gap_m, age, reason)
        if self.mode is FollowMode.FALLBACK:
            if self._fresh_since_s is None:
                self._fresh_since_s = now_s
            if now_s - self._fresh_since_s < cfg.rejoin_fresh_s - 1e-9:
                return FollowerCommand(FollowMode.FALLBACK, max(cruise_speed_mps, 0.0), p.max_accel_mps2,
                                       p.max_decel_mps2, None, True, error, desired, gap_m, age,
                                       self.fallback_reason)
            self.mode = None
            self.fallback_reason = ""
        if self.mode is None:
            self.mode = FollowMode.CLOSING if error > cfg.closing_exit_m else FollowMode.CACC
        elif self.mode is FollowMode.CACC and error > cfg.closing_enter_m:
            self.mode = FollowMode.CLOSING
            self._closing.reset()
        elif self.mode is FollowMode.CLOSING and error <= cfg.closing_exit_m:
            self.mode = FollowMode.CACC
            self._law.reset()
        law = self._law if self.mode is FollowMode.CACC else self._closing
        out = law.step(CaccInputs(now_s, speed_mps, accel_mps2, gap_m, predecessor, gap_rate_mps, gaps, upstream))
        return FollowerCommand(self.mode, out.speed_mps, out.max_accel_mps2, out.max_decel_mps2, out.accel_mps2,
                               False, out.spacing_error_m, desired, gap_m, age)
