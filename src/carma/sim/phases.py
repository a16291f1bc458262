"""The world's step phases: pure functions of the fleet, the road and the step.

Each phase reads and writes :class:`carma.sim.fleet.Fleet` columns, vectorised over
vehicles; none keeps state of its own, emits events or draws random numbers (the
:class:`carma.sim.world.World` that calls them does that), so each can be tested alone.
The world runs them in this order every step::

    car_following          IDM towards the leader(s) and the nearest fixed obstacle
    track_disturbances     scripted speed profiles of human-driven vehicles
    (human.apply_controls  robotic commands or the simulated human of CARMA vehicles)
    mobil_lane_changes     MOBIL decisions of traffic, conflicts resolved by gain
    (insertion_speed       how fast entering traffic may be placed: flows, initial fill)
    integrate              plant (actuator lag, jerk limit, no reversing), lateral motion
    departed               vehicles past the end of the road
    overlapping            footprints that touch (collisions)

``signals`` is the list of :class:`SignalGroupState` of the step (computed once per step:
a pure function of the world time).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from carma.sim.collision import overlapping_pairs
from carma.sim.events import SpeedDisturbance
from carma.sim.roads import SIGNAL_RED, SIGNAL_YELLOW, Road
from carma.sim.traffic import FREE_GAP_M, NO_VEHICLE, IdmParams, LaneIndex, idm_accel

if TYPE_CHECKING:
    from carma.sim.fleet import Fleet
    from carma.sim.truth import SignalGroupState

__all__ = [
    "LaneTable",
    "ActiveDisturbance",
    "desired_speed",
    "pair_accel",
    "obstacle_accel",
    "car_following",
    "track_disturbances",
    "target_lane_check",
    "mobil_lane_changes",
    "start_lane_change",
    "draw_speed_factors",
    "insertion_speed",
    "integrate",
    "departed",
    "overlapping",
    "halt",
    "red_crossings",
]

YELLOW_STOP_DECEL_MPS2 = 3.0  # a human stops at yellow if it needs no harder braking
SIGNAL_SIGHT_M = 250.0  # stop lines further ahead are not yet reacted to
MERGE_URGENCY_MPS2 = 1.0  # extra MOBIL incentive to leave a lane that ends
DISTURBANCE_GAIN_PER_S = 2.0  # how hard a scripted driver tracks its speed profile


@dataclass(frozen=True, eq=False)
class LaneTable:
    """The per-lane numbers of a road the phases index by lane (built once per world)."""

    road: Road
    speed_limit_mps: np.ndarray
    start_m: np.ndarray
    end_m: np.ndarray
    change_from_m: np.ndarray
    enter_allowed: np.ndarray
    road_length_m: float

    @classmethod
    def of(cls, road: Road) -> LaneTable:
        lanes = road.lanes
        return cls(road,
                   np.array([ln.speed_limit_mps for ln in lanes]),
                   np.array([ln.start_m for ln in lanes]),
                   np.array([ln.end_m for ln in lanes]),
                   np.array([ln.change_from_m for ln in lanes]),
                   np.array([ln.enter_allowed for ln in lanes]),
                   road.length_m)

    def ends_early(self, lane: np.ndarray) -> np.ndarray:
        """True for lanes that end before the road does (a merge is needed)."""
        return self.end_m[lane] < self.road_length_m - 1e-6


@dataclass
class ActiveDisturbance:
    """A scripted speed disturbance in progress: its profile from ``v_start`` back to
    ``v_return``, over at ``end_s`` (world time)."""

    spec: SpeedDisturbance
    v_start: float
    v_return: float
    end_s: float


# --------------------------------------------------------------------- car following
def desired_speed(f: Fleet, lanes: LaneTable, idx: np.ndarray) -> np.ndarray:
    """Desired speed of vehicles ``idx``: their own, else a fraction of the speed limit
    (a ramp's own limit before its taper ends)."""
    lane = f.lane[idx]
    limit = lanes.speed_limit_mps[lane]
    for ln in lanes.road.lanes:
        if ln.ramp_speed_limit_mps is not None:
            limit = np.where((lane == ln.index) & (f.s_m[idx] < ln.taper_end_m),
                             ln.ramp_speed_limit_mps, limit)
    return np.where(np.isnan(f.v0_mps[idx]), f.v0_factor[idx] * limit, f.v0_mps[idx])


def pair_accel(f: Fleet, lanes: LaneTable, i: np.ndarray, leader: np.ndarray,
               gap: np.ndarray | None = None, v_leader: np.ndarray | None = None,
               v0: np.ndarray | None = None) -> np.ndarray:
    """IDM acceleration of vehicles ``i`` behind ``leader`` (NO_VEHICLE = free road);
    ``gap``, ``v_leader`` and ``v0`` default to the fleet's."""
    has = leader != NO_VEHICLE
    ld = np.where(has, leader, 0)
    if gap is None:
        gap = np.where(has, f.s_m[ld] - f.length_m[ld] - f.s_m[i], FREE_GAP_M)
    if v_leader is None:
        v_leader = np.where(has, f.v_mps[ld], 0.0)
    if v0 is None:
        v0 = desired_speed(f, lanes, i)
    return idm_accel(f.v_mps[i], v0, gap, v_leader, f.headway_s[i], f.idm_accel_mps2[i],
                     f.idm_decel_mps2[i], f.min_gap_m[i], f.idm_delta[i])


def obstacle_accel(f: Fleet, lanes: LaneTable, signals: list[SignalGroupState], i: np.ndarray,
                   lane: np.ndarray, v0: np.ndarray) -> np.ndarray:
    """IDM acceleration of vehicles ``i`` towards the nearest fixed obstacle in ``lane``
    (its end, a stop line at red, or at yellow when stopping needs at most
    YELLOW_STOP_DECEL_MPS2); +inf where there is none."""
    out = np.full(len(i), np.inf)
    s = f.s_m[i]
    end = lanes.end_m[lane]
    hard_end = end < lanes.road_length_m - 1e-6
    gap = np.where(hard_end & (s <= end), end - s, FREE_GAP_M)
    for g in signals:
        if g.state not in (SIGNAL_RED, SIGNAL_YELLOW) or not g.lanes:
            continue
        to_line = g.stop_line_m - s
        ctl = np.isin(lane, g.lanes) & (to_line > 0.0) & (to_line < SIGNAL_SIGHT_M)
        if g.state == SIGNAL_YELLOW:
            needed = f.v_mps[i] ** 2 / (2.0 * np.maximum(to_line, 0.01))
            ctl &= needed <= YELLOW_STOP_DECEL_MPS2
        gap = np.where(ctl, np.minimum(gap, to_line), gap)
    obstacle = gap < FREE_GAP_M
    if np.any(obstacle):
        a = idm_accel(f.v_mps[i], v0, gap, 0.0, f.headway_s[i], f.idm_accel_mps2[i],
                      f.idm_decel_mps2[i], f.min_gap_m[i], f.idm_delta[i])
        out = np.where(obstacle, a, out)
    return out


def car_following(f: Fleet, lanes: LaneTable, signals: list[SignalGroupState],
                  index: LaneIndex) -> tuple[np.ndarray, np.ndarray]:
    """Every vehicle's IDM acceleration (the most restrictive of its leader in each lane
    it occupies and the nearest obstacle) and the leaders, shape (2, n)."""
    i = np.arange(len(f))
    v0 = desired_speed(f, lanes, i)
    leaders = index.leaders()
    acc = pair_accel(f, lanes, i, leaders[0], v0=v0)
    acc = np.minimum(acc, np.where(leaders[1] != NO_VEHICLE,
                                   pair_accel(f, lanes, i, leaders[1], v0=v0), np.inf))
    acc = np.minimum(acc, obstacle_accel(f, lanes, signals, i, f.lane, v0))
    return acc, leaders


def track_disturbances(f: Fleet, lanes: LaneTable, signals: list[SignalGroupState],
                       leaders: np.ndarray, acc: np.ndarray,
                       disturbances: dict[str, ActiveDisturbance], time_s: float) -> None:
    """Scripted speed disturbances (human-driven vehicles): track the profile, never closer
    than car following allows.  Writes ``acc``; drops finished or departed ones."""
    for name in list(disturbances):
        dist = disturbances[name]
        k = f.row(name)
        if k is None or time_s >= dist.end_s:
            del disturbances[name]
            continue
        v_ref, dv_ref = dist.spec.reference_speed(time_s, dist.v_start, dist.v_return)
        track = dv_ref + DISTURBANCE_GAIN_PER_S * (v_ref - f.v_mps[k])
        far = np.array([1e3])  # the profile, not a desired speed, sets the pace
        follow = min(float(pair_accel(f, lanes, np.array([k]), leaders[row, k:k + 1], v0=far)[0])
                     for row in (0, 1))
        acc[k] = min(track, follow, obstacle_accel(f, lanes, signals, np.array([k]), f.lane[[k]],
                                                   far)[0])


# --------------------------------------------------------------------- lane changes
def target_lane_check(f: Fleet, lanes: LaneTable, signals: list[SignalGroupState],
                      index: LaneIndex, cand: np.ndarray, target: np.ndarray,
                      safe_decel: float | None = None):
    """Whether vehicles ``cand`` may move into lanes ``target`` now (the lane exists here
    and may be entered, changing is allowed at this point, both new gaps are positive and
    neither the vehicle nor its new follower must brake harder than ``safe_decel``, default
    each one's MOBIL ``b_safe``).

    Returns ``(ok, a_c_new, a_n_new, new_follower, gap_to_new_follower_m)``."""
    nl = lanes.road.lane_count
    valid = (target >= 0) & (target < nl)
    t = np.clip(target, 0, nl - 1)
    s = f.s_m[cand]
    valid &= (lanes.start_m[t] <= s - f.length_m[cand]) & (s < lanes.end_m[t] - 5.0)
    valid &= lanes.enter_allowed[t]
    valid &= s >= lanes.change_from_m[f.lane[cand]]
    lead, foll = index.neighbours(t, s)
    has_l, has_f = lead != NO_VEHICLE, foll != NO_VEHICLE
    ld, fl = np.maximum(lead, 0), np.maximum(foll, 0)
    gap_l = np.where(has_l, f.s_m[ld] - f.length_m[ld] - s, FREE_GAP_M)
    gap_f = np.where(has_f, s - f.length_m[cand] - f.s_m[fl], FREE_GAP_M)
    v0 = desired_speed(f, lanes, cand)
    a_c_new = pair_accel(f, lanes, cand, lead, gap=gap_l)
    a_c_new = np.minimum(a_c_new, obstacle_accel(f, lanes, signals, cand, t, v0))
    a_n_new = np.where(has_f, pair_accel(f, lanes, fl, np.where(has_f, cand, NO_VEHICLE),
                                         gap=gap_f, v_leader=f.v_mps[cand]), 0.0)
    b_safe = f.safe_decel_mps2[cand] if safe_decel is None else np.full(len(cand), safe_decel)
    safe = (gap_l > 0.0) & (gap_f > 0.0) & (a_n_new >= -b_safe) & (a_c_new >= -b_safe)
    return valid & safe, a_c_new, a_n_new, foll, gap_f


def mobil_lane_changes(f: Fleet, lanes: LaneTable, signals: list[SignalGroupState],
                       index: LaneIndex, leaders: np.ndarray, human_acc: np.ndarray,
                       time_s: float) -> list[tuple[int, int]]:
    """MOBIL decisions of the vehicles that change lanes on their own: ``[(row, target
    lane)]`` to start now, in decreasing gain.  Of two vehicles moving into the same lane
    at once near each other (from both sides, or one just behind the other) only the larger
    gain goes.  ``human_acc``: every vehicle's acceleration as a human would drive."""
    n = len(f)
    idle = (f.lc_to < 0) & ~f.crashed
    cand = np.nonzero(idle & f.mobil & (time_s >= f.cooldown_until_s))[0]
    best_gain = np.full(n, -np.inf)
    best_lane = np.full(n, -1)
    if len(cand):
        m = len(cand)
        lane_c = f.lane[cand]
        own_lane_ends = lanes.ends_early(lane_c)
        # both directions in one (elementwise) check: left for the first m, right for the rest
        targets = np.concatenate([lane_c + 1, lane_c - 1])
        ok2, a_c_new2, a_n_new2, foll2, _ = target_lane_check(
            f, lanes, signals, index, np.concatenate([cand, cand]), targets)
        a_c = human_acc[cand]
        p = f.politeness[cand]
        old_terms = None  # the old follower's side of the gain: the same for both directions
        for half, direction in enumerate((+1, -1)):
            part = slice(half * m, (half + 1) * m)
            ok = ok2[part]
            if not np.any(ok):
                continue
            target, a_c_new, a_n_new, foll_new = targets[part], a_c_new2[part], a_n_new2[part], foll2[part]
            if old_terms is None:
                _, old_f = index.neighbours(lane_c, f.s_m[cand] - 1e-6)
                lead_i = leaders[0, cand]
                has_o = old_f != NO_VEHICLE
                o = np.maximum(old_f, 0)
                li = np.maximum(lead_i, 0)
                gap_o = np.where(lead_i != NO_VEHICLE, f.s_m[li] - f.length_m[li] - f.s_m[o], FREE_GAP_M)
                v_lo = np.where(lead_i != NO_VEHICLE, f.v_mps[li], 0.0)
                old_terms = (np.where(has_o, pair_accel(f, lanes, o, lead_i, gap=gap_o, v_leader=v_lo), 0.0),
                             np.where(has_o, human_acc[o], 0.0))
            a_o_new, a_o = old_terms
            a_n = np.where(foll_new != NO_VEHICLE, human_acc[np.maximum(foll_new, 0)], 0.0)
            gain = (a_c_new - a_c) + p * ((a_n_new - a_n) + (a_o_new - a_o)) - f.threshold_mps2[cand]
            gain += f.keep_right_mps2[cand] * (-direction)  # keep right
            gain += np.where(own_lane_ends & (f.s_m[cand] >= lanes.change_from_m[lane_c]),
                             MERGE_URGENCY_MPS2, 0.0)
            gain = np.where(ok, gain, -np.inf)
            better = gain > np.maximum(best_gain[cand], 0.0)
            best_gain[cand] = np.where(better, gain, best_gain[cand])
            best_lane[cand] = np.where(better, target, best_lane[cand])
    chosen = np.nonzero(best_lane >= 0)[0]
    accepted: list[int] = []
    for k in chosen[np.argsort(-best_gain[chosen], kind="stable")]:
        clash = False
        for j in accepted:
            if best_lane[j] == best_lane[k]:
                reach = (max(f.length_m[j], f.length_m[k]) + f.min_gap_m[k]
                         + f.headway_s[k] * max(f.v_mps[j], f.v_mps[k]))
                clash = abs(f.s_m[j] - f.s_m[k]) < reach
                if clash:
                    break
        if not clash:
            accepted.append(int(k))
    return [(k, int(best_lane[k])) for k in accepted]


def start_lane_change(f: Fleet, k: int, target: int, duration_s: float, time_s: float) -> None:
    """Row ``k`` starts changing into lane ``target``, taking ``duration_s``; MOBIL waits
    its cooldown after the change ends."""
    f.lc_from[k] = f.lane[k]
    f.lc_to[k] = target
    f.lc_progress[k] = 0.0
    f.lc_duration_s[k] = duration_s
    f.cooldown_until_s[k] = time_s + duration_s + f.cooldown_s[k]


# --------------------------------------------------------------------- entering traffic
def draw_speed_factors(rng: np.random.Generator, n: int, mean: float, std: float) -> np.ndarray:
    """``n`` desired-speed factors ~ N(mean, std) clipped to 0.6..1.4 (all ``mean`` when
    ``std`` is 0, drawing nothing)."""
    return np.clip(rng.normal(mean, std, size=n), 0.6, 1.4) if std > 0 else np.full(n, mean)


def insertion_speed(f: Fleet, lane: int, s: float, length: float, speed: float,
                    idm: IdmParams) -> float | None:
    """The highest speed (at most ``speed``, in 0.5 m/s steps) at which a vehicle can be
    inserted with its front at ``s`` in ``lane`` so that neither it nor its new follower
    needs more than comfortable IDM braking; None when there is no room at all."""
    candidates = np.concatenate([np.arange(speed, 0.0, -0.5), [0.0]])
    ok = np.ones(len(candidates), dtype=bool)
    if len(f):
        occ = (f.lane == lane) | (f.second_lane() == lane)
        ahead = occ & (f.s_m >= s)
        behind = occ & (f.s_m < s)
        if np.any(ahead):
            k = np.nonzero(ahead)[0][np.argmin(f.s_m[ahead])]
            gap = f.s_m[k] - f.length_m[k] - s
            if gap < idm.min_gap_m + 0.5:
                return None
            a = idm_accel(candidates, max(speed, 0.1), gap, f.v_mps[k], idm.time_headway_s,
                          idm.max_accel_mps2, idm.comfortable_decel_mps2, idm.min_gap_m,
                          idm.delta)
            ok &= a >= -idm.comfortable_decel_mps2
        if np.any(behind):
            k = np.nonzero(behind)[0][np.argmax(f.s_m[behind])]
            gap = s - length - f.s_m[k]
            if gap < f.min_gap_m[k] + 0.5:
                return None
            a = idm_accel(np.full(len(candidates), f.v_mps[k]), 30.0, gap, candidates,
                          f.headway_s[k], f.idm_accel_mps2[k], f.idm_decel_mps2[k],
                          f.min_gap_m[k], f.idm_delta[k])
            ok &= a >= -f.idm_decel_mps2[k]
    if not np.any(ok):
        return None
    return float(candidates[np.argmax(ok)])


# --------------------------------------------------------------------- plant and motion
def integrate(f: Fleet, road: Road, acc_cmd: np.ndarray, dt: float) -> list[tuple[int, int]]:
    """Advance the plant and the lateral motion by ``dt`` for commanded accelerations
    ``acc_cmd`` (already within the plant's limits).

    Longitudinal: exact first-order actuator response, then the jerk limit; the mean
    acceleration over the step moves the vehicle (trapezoid where the jerk limit cut in);
    a vehicle coming to rest inside the step stops at its stopping point and holds;
    crashed vehicles stay put.  Lateral: a lane change progresses in time along a
    smoothstep between the lane centres (which follow ramp tapers); the vehicle counts in
    the target lane from half-way; yaw follows the lateral motion.

    Returns ``[(row, lane)]`` of lane changes completed in this step."""
    moving = ~f.crashed
    a0, v0, tau = f.a_mps2, f.v_mps, f.tau_s
    tau_pos = np.maximum(tau, 1e-9)
    decay = np.where(tau > 0.0, np.exp(-dt / tau_pos), 0.0)
    lagged = acc_cmd + (a0 - acc_cmd) * decay  # exact first-order response
    a_new = a0 + np.clip(lagged - a0, -f.jerk_mps3 * dt, f.jerk_mps3 * dt)
    # mean acceleration over the step: exact for the first-order response, trapezoid
    # where the jerk limit cut in
    a_mean = np.where(tau > 0.0, acc_cmd + (a0 - acc_cmd) * (tau_pos / dt) * (1.0 - decay),
                      acc_cmd)
    a_mean = np.where(a_new != lagged, 0.5 * (a0 + a_new), a_mean)
    v_new = v0 + a_mean * dt
    ds = 0.5 * (v0 + v_new) * dt
    stop = v_new < 0.0
    if np.any(stop):
        # came to rest inside the step: travel to the stopping point and hold
        ds = np.where(stop, np.where(a_mean < 0, v0 ** 2 / (-2.0 * np.minimum(a_mean, -1e-9)),
                                     0.0), ds)
        v_new = np.where(stop, 0.0, v_new)
        a_new = np.where(stop, 0.0, a_new)
    at_rest = (v_new == 0.0) & (a_new < 0.0)
    a_new = np.where(at_rest, 0.0, a_new)
    ds = np.where(moving, ds, 0.0)
    v_new = np.where(moving, v_new, 0.0)
    a_new = np.where(moving, a_new, 0.0)
    s_new = f.s_m + ds
    changing = f.lc_to >= 0
    prog = np.where(changing & moving, f.lc_progress + dt / np.maximum(f.lc_duration_s, 1e-6),
                    f.lc_progress)
    done = changing & (prog >= 1.0)
    w = np.clip(prog, 0.0, 1.0)
    w = w * w * (3.0 - 2.0 * w)
    d_from = road.lane_center_offset_m(f.lc_from, s_new)
    d_to = road.lane_center_offset_m(np.where(changing, f.lc_to, f.lc_from), s_new)
    d_new = np.where(changing, d_from * (1.0 - w) + d_to * w, d_from)
    lane_new = np.where(changing & (prog >= 0.5), f.lc_to, f.lc_from)
    lateral = d_new - f.d_m
    rel_yaw = np.where(ds > 1e-3, np.arctan2(lateral, np.maximum(ds, 1e-9)), f.rel_yaw_rad)
    yaw = road.heading_yaw_rad(s_new - f.length_m / 2.0) + rel_yaw
    f.yaw_rate_rps[:] = ((yaw - f.yaw_rad + math.pi) % (2 * math.pi) - math.pi) / dt
    f.yaw_rad[:] = yaw
    f.rel_yaw_rad[:] = rel_yaw
    f.s_m[:] = s_new
    f.d_m[:] = d_new
    f.v_mps[:] = v_new
    f.a_mps2[:] = a_new
    f.a_cmd_mps2[:] = acc_cmd
    f.distance_m[:] = f.distance_m + ds
    f.time_in_s[:] = f.time_in_s + dt
    f.lane[:] = lane_new
    f.lc_progress[:] = np.where(done, 0.0, prog)
    completed = [(int(k), int(f.lc_to[k])) for k in np.nonzero(done)[0]]
    f.lc_from[:] = np.where(done, f.lc_to, f.lc_from)
    f.lc_to[:] = np.where(done, -1, f.lc_to)
    return completed


def departed(f: Fleet, road: Road) -> np.ndarray:
    """Mask of the vehicles past the end of the road (crashed ones stay)."""
    return (f.s_m >= road.length_m) & ~f.crashed


def overlapping(f: Fleet, road: Road) -> list[tuple[int, int]]:
    """Row pairs ``(i, j)``, ``i < j``, whose footprints overlap now."""
    e, n, _, _ = road.to_enu(f.s_m - f.length_m / 2.0, f.d_m)
    return overlapping_pairs(np.column_stack([e, n]), f.yaw_rad, f.length_m, f.width_m)


def halt(f: Fleet, rows: tuple[int, ...]) -> None:
    """Crashed vehicles stop where they are and stay stopped."""
    for k in rows:
        f.crashed[k] = True
        f.v_mps[k] = 0.0
        f.a_mps2[k] = 0.0


def red_crossings(f: Fleet, signals: list[SignalGroupState], s_before: np.ndarray) -> np.ndarray:
    """Rows whose front bumper passed a stop line at red between ``s_before`` and now
    (``s_before < stop_line <= s_m``, in a lane the group controls)."""
    hit = np.zeros(len(f), dtype=bool)
    for g in signals:
        if g.state != SIGNAL_RED or not g.lanes:
            continue
        hit |= np.isin(f.lane, g.lanes) & (s_before < g.stop_line_m) & (f.s_m >= g.stop_line_m)
    return np.nonzero(hit)[0]
