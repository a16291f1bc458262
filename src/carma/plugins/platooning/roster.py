"""The platoon roster: who is in the platoon, in order, and when each was last heard.

Every vehicle of a platoon -- leader and followers alike -- keeps one, fed from the
STATUS operations carrying its platoon id (the header's plan id) and from its own state.
Members are ordered by downtrack distance, the leader (furthest along the route) first,
the rear member last.  A member whose STATUS stops for 3 STATUS periods (300 ms at
CARMA v2's 100 ms) is dropped by :meth:`PlatoonRoster.expire`; the host itself never
expires.  The roster never holds more than ``max_size`` vehicles (CARMA v2: 10): a STATUS
from an extra vehicle is refused, not added.

Pure: time is passed in as ``now_s``; nothing is sent from here.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from carma.plugins.platooning.operations import (
    STATUS_PERIOD_S,
    PlatoonParamsError,
    StatusParams,
)

__all__ = ["MAX_PLATOON_SIZE", "MISSED_STATUS_PERIODS", "Member", "PlatoonRoster"]

#: CARMA v2's maximum platoon size (vehicles, leader included).
MAX_PLATOON_SIZE = 10
#: A member is lost after this many missed STATUS periods (CARMA v2).
MISSED_STATUS_PERIODS = 3


@dataclass(frozen=True, slots=True)
class Member:
    """One platoon member as last heard: ids, downtrack (m), speeds (m/s), acceleration, time heard (s)."""

    static_id: str
    bsm_id: str
    downtrack_m: float
    speed_mps: float
    cmd_speed_mps: float
    accel_mps2: float | None
    last_status_s: float


class PlatoonRoster:
    """Members of one platoon, ordered leader first; see the module docstring."""

    def __init__(self, host_static_id: str, host_bsm_id: str = "", max_size: int = MAX_PLATOON_SIZE,
                 status_period_s: float = STATUS_PERIOD_S, missed_periods: int = MISSED_STATUS_PERIODS) -> None:
        if not host_static_id:
            raise PlatoonParamsError("platoon roster: host_static_id must be non-empty")
        if isinstance(max_size, bool) or not isinstance(max_size, int) or max_size < 1:
            raise PlatoonParamsError(f"platoon roster: max_size must be an int >= 1, got {max_size!r}")
        if not (math.isfinite(status_period_s) and status_period_s > 0.0):
            raise PlatoonParamsError(f"platoon roster: status_period_s must be > 0, got {status_period_s!r}")
        if isinstance(missed_periods, bool) or not isinstance(missed_periods, int) or missed_periods < 1:
            raise PlatoonParamsError(f"platoon roster: missed_periods must be an int >= 1, got {missed_periods!r}")
        self.host_static_id = host_static_id
        self.host_bsm_id = host_bsm_id
        self.max_size = max_size
        #: A member unheard for longer than this is lost (s).
        self.member_timeout_s = status_period_s * missed_periods
        self._members: dict[str, Member] = {}
        #: STATUS messages refused because the platoon was full.
        self.refused_full = 0

    # -- updates --------------------------------------------------------------------------
    def update_host(self, downtrack_m: float, speed_mps: float, cmd_speed_mps: float, now_s: float,
                    accel_mps2: float | None = None) -> None:
        """Record the host's own state (the host is always a member of its roster)."""
        self._members[self.host_static_id] = Member(self.host_static_id, self.host_bsm_id, float(downtrack_m),
                                                    float(speed_mps), float(cmd_speed_mps), accel_mps2, now_s)

    def update_status(self, static_id: str, bsm_id: str, status: StatusParams, now_s: float) -> bool:
        """Record a member's STATUS.  False (and nothing recorded) when a new member would overfill."""
        if static_id == self.host_static_id:
            return True  # the host's own echo: its state comes from update_host
        if static_id not in self._members and len(self._members) >= self.max_size:
            self.refused_full += 1
            return False
        self._members[static_id] = Member(static_id, bsm_id, status.downtrack_m, status.speed_mps,
                                          status.cmd_speed_mps, status.accel_mps2, now_s)
        return True

    def remove(self, static_id: str) -> Member | None:
        """Drop a member (it left); returns it, or None if it was not a member.  The host is not removed."""
        if static_id == self.host_static_id:
            return None
        return self._members.pop(static_id, None)

    def expire(self, now_s: float) -> list[Member]:
        """Drop members unheard for more than the member timeout; returns them, leader first."""
        lost = [m for sid, m in self._members.items()
                if sid != self.host_static_id and now_s - m.last_status_s > self.member_timeout_s + 1e-9]
        for member in lost:
            del self._members[member.static_id]
        return sorted(lost, key=lambda m: -m.downtrack_m)

    def clear(self) -> None:
        """Forget every member but the host (the host left or the platoon dissolved)."""
        host = self._members.get(self.host_static_id)
        self._members = {} if host is None else {self.host_static_id: host}

    # -- queries --------------------------------------------------------------------------
    @property
    def members(self) -> list[Member]:
        """Members leader first (furthest downtrack first; ties by static id, so the order is stable)."""
        return sorted(self._members.values(), key=lambda m: (-m.downtrack_m, m.static_id))

    @property
    def size(self) -> int:
        """Number of members, the host included (1 when the host is alone or not yet recorded)."""
        return max(len(self._members), 1)

    @property
    def leader(self) -> Member | None:
        members = self.members
        return members[0] if members else None

    @property
    def rear(self) -> Member | None:
        members = self.members
        return members[-1] if members else None

    def __contains__(self, static_id: object) -> bool:
        return static_id in self._members

    def get(self, static_id: str) -> Member | None:
        return self._members.get(static_id)

    def position(self, static_id: str) -> int | None:
        """0 for the leader, 1 for the first follower, ...; None if not a member."""
        for index, member in enumerate(self.members):
            if member.static_id == static_id:
                return index
        return None

    def predecessor(self, static_id: str) -> Member | None:
        """The member just ahead of ``static_id`` (None for the leader or a non-member)."""
        index = self.position(static_id)
        return None if not index else self.members[index - 1]

    def length_m(self, vehicle_length_m: float) -> float:
        """Platoon length from the leader's front to the rear's back (downtrack spread + one vehicle)."""
        members = self.members
        if not members:
            return 0.0
        return members[0].downtrack_m - members[-1].downtrack_m + vehicle_length_m
