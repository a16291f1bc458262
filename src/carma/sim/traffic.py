"""Car-following (IDM) and lane-changing (MOBIL) models, vectorised over vehicles.

Positions are road coordinates: ``s`` is the *front bumper* distance along the road (m),
so the bumper-to-bumper gap to a leader is ``s_leader - length_leader - s``.

IDM (Treiber, Hennecke, Helbing 2000)::

    a = a_max * (1 - (v / v0)**delta - (s_star / gap)**2)
    s_star = s0 + max(0, v*T + v*dv / (2*sqrt(a_max*b)))     dv = v - v_leader

MOBIL (Kesting, Treiber, Helbing 2007), the symmetric rule with a keep-right bias::

    change if  a_n_new >= -b_safe  and  a_c_new >= -b_safe  and
               (a_c_new - a_c) + p*((a_n_new - a_n) + (a_o_new - a_o)) > threshold + bias
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

__all__ = [
    "IdmParams",
    "MobilParams",
    "idm_accel",
    "LaneIndex",
    "NO_VEHICLE",
    "FREE_GAP_M",
]

NO_VEHICLE = -1
FREE_GAP_M = 1.0e6  # gap used when there is no leader
_MIN_GAP_M = 0.01


def _pos(unit: str) -> dict:
    return {"min": 1e-6, "unit": unit}


@dataclass(frozen=True, slots=True)
class IdmParams:
    """IDM parameters (defaults from the CARMA reference table: T 1.5 s, a 1.0, b 1.67, s0 2).

    ``desired_speed_mps`` is used only where no other desired speed applies (a vehicle's
    own desired speed, or a fraction of the speed limit for traffic)."""

    desired_speed_mps: float = field(default=30.0, metadata=_pos("m/s"))
    time_headway_s: float = field(default=1.5, metadata={"min": 0.0, "unit": "s"})
    max_accel_mps2: float = field(default=1.0, metadata=_pos("m/s^2"))
    comfortable_decel_mps2: float = field(default=1.67, metadata=_pos("m/s^2"))
    min_gap_m: float = field(default=2.0, metadata={"min": 0.0, "unit": "m"})
    delta: float = field(default=4.0, metadata=_pos(""))


@dataclass(frozen=True, slots=True)
class MobilParams:
    """MOBIL parameters (politeness 0-0.5, b_safe 4 m/s^2, threshold 0.2 m/s^2)."""

    politeness: float = field(default=0.25, metadata={"min": 0.0, "max": 1.0})
    safe_decel_mps2: float = field(default=4.0, metadata=_pos("m/s^2"))
    threshold_mps2: float = field(default=0.2, metadata={"min": 0.0, "unit": "m/s^2"})
    keep_right_bias_mps2: float = field(default=0.1, metadata={"unit": "m/s^2"})
    lane_change_duration_s: float = field(default=3.0, metadata=_pos("s"))
    cooldown_s: float = field(default=4.0, metadata={"min": 0.0, "unit": "s"})


def idm_accel(v, v0, gap_m, v_leader, T, a_max, b, s0, delta=4.0) -> np.ndarray:
    """IDM acceleration (vectorised).  ``gap_m`` >= FREE_GAP_M means no leader."""
    v = np.asarray(v, dtype=float)
    gap = np.maximum(np.asarray(gap_m, dtype=float), _MIN_GAP_M)
    dv = v - np.asarray(v_leader, dtype=float)
    s_star = s0 + np.maximum(0.0, v * T + v * dv / (2.0 * np.sqrt(a_max * b)))
    free = 1.0 - (v / np.maximum(v0, 0.1)) ** delta
    interaction = np.where(np.asarray(gap_m) >= FREE_GAP_M, 0.0, (s_star / gap) ** 2)
    return a_max * (free - interaction)


class LaneIndex:
    """Vehicles sorted by lane and position, for leader / follower look-ups.

    A vehicle changing lanes occupies its source and target lanes; ``lane2`` gives the
    second lane (-1 when none).  ``leader_of(idx)`` and ``neighbours(lane, s)`` answer
    with vehicle indices (NO_VEHICLE when there is none).
    """

    _LANE_KEY = 1.0e6

    def __init__(self, s: np.ndarray, lane: np.ndarray, lane2: np.ndarray) -> None:
        n = len(s)
        second = np.nonzero(lane2 >= 0)[0]
        self.entry_vehicle = np.concatenate([np.arange(n), second])
        self.entry_lane = np.concatenate([lane, lane2[second]]).astype(int)
        self.entry_s = np.concatenate([s, s[second]])
        key = self.entry_lane * self._LANE_KEY + self.entry_s
        order = np.argsort(key, kind="stable")
        self.key = key[order]
        self.entry_vehicle = self.entry_vehicle[order]
        self.entry_lane = self.entry_lane[order]
        self.entry_s = self.entry_s[order]
        self.n = n

    def leaders(self) -> np.ndarray:
        """For every vehicle, its leader index in each lane it occupies, shape (2, n);
        row 1 is NO_VEHICLE for vehicles in one lane."""
        m = len(self.key)
        nxt = np.full(m, NO_VEHICLE)
        if m > 1:
            same = self.entry_lane[1:] == self.entry_lane[:-1]
            nxt[:-1] = np.where(same, self.entry_vehicle[1:], NO_VEHICLE)
        out = np.full((2, self.n), NO_VEHICLE)
        veh = self.entry_vehicle
        _, first_idx = np.unique(veh, return_index=True)
        second = np.ones(m, dtype=bool)
        second[first_idx] = False
        out[0, veh[first_idx]] = nxt[first_idx]
        out[1, veh[second]] = nxt[second]
        return out

    def neighbours(self, lane: np.ndarray, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(leader, follower) in ``lane`` of a point at front position ``s`` (vectorised).

        The leader is the nearest vehicle whose front is ahead of ``s``; the follower the
        nearest whose front is at or behind it."""
        q = np.asarray(lane) * self._LANE_KEY + np.asarray(s)
        j = np.searchsorted(self.key, q, side="right")
        m = len(self.key)
        lead = np.full(q.shape, NO_VEHICLE)
        foll = np.full(q.shape, NO_VEHICLE)
        ok = j < m
        jj = np.minimum(j, m - 1)
        if m:
            lead = np.where(ok & (self.entry_lane[jj] == lane), self.entry_vehicle[jj], NO_VEHICLE)
            jb = np.maximum(j - 1, 0)
            foll = np.where((j > 0) & (self.entry_lane[jb] == lane), self.entry_vehicle[jb],
                            NO_VEHICLE)
        return lead, foll
