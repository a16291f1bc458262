"""A member's following, bound to the platform: whom to follow, the radar check, the command.

:class:`MemberFollowing` is what the Platooning plug-in runs each loop (10 Hz) while the host
is a candidate or a follower.  Given the newest STATUS of every member ahead (the plug-in
keeps them, in roster order), it

* places the members at ``now`` and lets the :class:`~carma.plugins.platooning.control.LeaderSelector`
  choose the one to follow (PF, LF or APF);
* matches the radar's object directly ahead to the predecessor (by BSM id, else within
  ``cut_in_tolerance_m`` of the V2X gap): a match gives the gap and its rate, anything
  closer that does not match is a cut-in (the follower falls back to ACC);
* runs the :class:`~carma.plugins.platooning.follower.FollowerController` and keeps its
  command for the :class:`PlatoonFollowing` complex maneuver to hand to the executor in the
  same period;
* tells the forward-collision guard when that command follows the radar object ahead on its
  own fresh data (``PluginServices.declare_cooperative_following``): the guard's
  cooperative envelope (docs/SAFETY.md) then covers that object, and ends with the data;
* works out what the host reports in STATUS: the law's acceleration, or the guard's braking
  when the guard lowered the command.

It is not collision avoidance: the forward-collision guard runs under every command.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from carma.guidance.plugins import (
    ComplexManeuver,
    LongitudinalCommand,
    ManeuverInputs,
    PluginServices,
    speed_loop_accel_mps2,
)
from carma.plugins.platooning.control import (
    GapPolicy,
    LeaderSelector,
    MemberView,
    PredecessorData,
    gap_to_member_m,
)
from carma.plugins.platooning.follower import (
    FollowerCommand,
    FollowerController,
    FollowMode,
)
from carma.plugins.platooning.params import PlatooningParams

__all__ = ["COMMAND_VALID_S", "Heard", "MemberFollowing", "PlatoonFollowing", "predecessor_data"]

#: A follower command older than this is not used by the maneuver (the loop stopped) [s].
COMMAND_VALID_S = 0.35


@dataclass(slots=True)
class Heard:
    """The newest STATUS of a vehicle: its data and when it was sent (sender's stamp)."""

    bsm_id: str
    platoon_id: str
    downtrack_m: float
    speed_mps: float
    cmd_speed_mps: float
    accel_mps2: float | None
    sent_s: float
    heard_s: float


def predecessor_data(heard: Heard) -> PredecessorData | None:
    """A member's STATUS as the law's input (None when it sent no acceleration)."""
    if heard.accel_mps2 is None:
        return None
    return PredecessorData(heard.speed_mps, heard.accel_mps2, heard.sent_s, heard.cmd_speed_mps)


class PlatoonFollowing(ComplexManeuver):
    """The follower's reservation of the road ahead: each executor period it returns the
    command the plug-in's loop computed in that period.  The platform's ACC applies only in
    FALLBACK (CACC keeps a gap ACC would widen); the guard applies always, after it.

    ``source`` is the plug-in (or anything with ``follower_command(inputs)``,
    ``follower_uses_acc`` and ``plugin_name()``)."""

    def __init__(self, source: Any, start_dist_m: float, end_dist_m: float, start_speed_mps: float,
                 max_expected_speed_mps: float, lane_index: int, max_accel_mps2: float) -> None:
        super().__init__(start_dist_m, end_dist_m, start_speed_mps, 0.0, max_expected_speed_mps, lane_index,
                         planner=source.plugin_name(), max_accel_mps2=max_accel_mps2)
        self._source = source

    def compute_command(self, inputs: ManeuverInputs) -> LongitudinalCommand:
        return self._source.follower_command(inputs)

    def command_at(self, inputs: ManeuverInputs, acc: Any = None) -> LongitudinalCommand:
        command = self.compute_command(inputs)
        speed = min(max(command.speed_mps, 0.0), self.max_expected_speed_mps)
        command = LongitudinalCommand(speed, command.max_accel_mps2, max_decel_mps2=command.max_decel_mps2)
        if acc is not None and self._source.follower_uses_acc:
            return acc.apply(command, inputs)
        return command


class MemberFollowing:
    """One member's following state and its binding to guidance (module docstring).

    ``event(at_s, event, other_id, detail)`` reports fallbacks (the plug-in's reporter)."""

    def __init__(self, services: PluginServices, params: PlatooningParams, policy: GapPolicy,
                 follower: FollowerController, selector: LeaderSelector,
                 event: Callable[[float, str, str, str], None]) -> None:
        self.services = services
        self.params = params
        self.policy = policy
        self.follower = follower
        self.selector = selector
        self._event = event
        self.command: FollowerCommand | None = None
        self.command_at_s = -math.inf
        self._previous_law_speed_mps = math.inf  # the law's command of the period before
        #: Static id of the member followed ("" when none).
        self.following_id = ""

    def reset(self) -> None:
        """The host stopped following: forget the laws' state and withdraw from the guard."""
        self.follower.reset()
        self.selector.reset()
        self.command = None
        self.following_id = ""
        self.services.declare_cooperative_following("", 0.0)

    # -- each loop ---------------------------------------------------------------------
    def follow(self, now: float, heard: list[tuple[str, Heard]]) -> None:
        """Run the follower controller for this period on ``heard``, the members ahead in
        roster order (the last one the predecessor); empty: the radar's ACC gap only."""
        vehicle = self.services.vehicle
        length = self.params.vehicle_length_m
        views = [MemberView(sid, h.downtrack_m + h.speed_mps * max(now - h.sent_s, 0.0), h.speed_mps, length)
                 for sid, h in heard]
        radar = self.services.leader()
        cruise = self.cruise_speed(now)
        if not views:
            gap = radar.gap_m if radar is not None and radar.gap_m is not None else math.inf
            self._set_command(now, self.follower.step(now, vehicle.speed_mps, vehicle.accel_mps2,
                                                      gap if math.isfinite(gap) else 1e3, None, cruise))
            self.following_id = ""
            self.services.declare_cooperative_following("", 0.0)
            return
        index = self.selector.select(vehicle.downtrack_m, vehicle.speed_mps, views)
        sid, followed = heard[index]
        gaps = len(views) - index
        v2x_gap = gap_to_member_m(vehicle.downtrack_m, views, index)
        _, pred = heard[-1]
        pred_gap_v2x = gap_to_member_m(vehicle.downtrack_m, views, len(views) - 1)
        consistent = True
        gap_rate = None
        gap = v2x_gap
        if radar is not None and radar.gap_m is not None:
            matches = (pred.bsm_id and radar.bsm_id.upper() == pred.bsm_id.upper()) or \
                abs(radar.gap_m - pred_gap_v2x) <= self.params.cut_in_tolerance_m
            if not matches and radar.gap_m < pred_gap_v2x:
                consistent = False  # something is between the host and its predecessor
            elif matches and gaps == 1:
                gap, gap_rate = radar.gap_m, radar.speed_mps - vehicle.speed_mps
        data = predecessor_data(followed)
        # the vehicle the followed one follows (PF): its data bridge the followed one's lost STATUS
        upstream = predecessor_data(heard[index - 1][1]) if index >= 1 else None
        self.following_id = sid
        command = self.follower.step(now, vehicle.speed_mps, vehicle.accel_mps2, gap, data, cruise,
                                     gap_rate_mps=gap_rate, gaps=gaps, radar_consistent=consistent,
                                     upstream=upstream)
        self._set_command(now, command)
        # the guard's cooperative envelope covers the radar object directly ahead only when the
        # law feeds forward that very vehicle's fresh data (PF, matched by BSM id)
        cooperative = (not command.uses_acc and gap_rate is not None and data is not None and radar is not None
                       and bool(pred.bsm_id) and radar.bsm_id.upper() == pred.bsm_id.upper())
        self.services.declare_cooperative_following(radar.bsm_id if cooperative else "",
                                                    data.stamp_s if cooperative else 0.0)

    def cruise_speed(self, now: float) -> float:
        """What a member on the platform's ACC asks for: the route's limit, the operator's if lower."""
        route = self.services.route
        cap = self.services.maneuver_planner.limits.speed_cap_mps
        operator = self.services.operator_speed_limit
        if operator is not None:
            cap = min(cap, operator.speed_mps)
        if route is None:
            return cap
        return min(route.speed_limit_at(self.services.vehicle.downtrack_m, now), cap)

    def _set_command(self, now: float, command: FollowerCommand) -> None:
        previous = self.command.mode if self.command is not None else None
        if command.mode is FollowMode.FALLBACK and previous is not FollowMode.FALLBACK:
            self._event(now, "fallback_started", self.following_id, command.reason)
            self.services.log.warning(f"Platooning: falling back to ACC: {command.reason}")
        elif previous is FollowMode.FALLBACK and command.mode is not FollowMode.FALLBACK:
            self._event(now, "fallback_ended", self.following_id, "platoon data fresh again")
        self._previous_law_speed_mps = self.command.speed_mps if self.command is not None else math.inf
        self.command = command
        self.command_at_s = now

    # -- what the maneuver sends and STATUS reports -------------------------------------
    @property
    def uses_acc(self) -> bool:
        """The command needs the platform's ACC (fallback, or no fresh command)."""
        command = self.command
        return command is None or command.uses_acc or self.services.now() - self.command_at_s > COMMAND_VALID_S

    def maneuver_command(self, inputs: ManeuverInputs) -> LongitudinalCommand:
        """The command :class:`PlatoonFollowing` sends (the loop's, or the cruise speed under ACC)."""
        command = self.command
        if command is None or inputs.now_s - self.command_at_s > COMMAND_VALID_S:
            limits = self.services.maneuver_planner.limits
            return LongitudinalCommand(self.cruise_speed(inputs.now_s), limits.max_accel_mps2,
                                       max_decel_mps2=limits.max_decel_mps2)
        return LongitudinalCommand(command.speed_mps, command.max_accel_mps2, max_decel_mps2=command.max_decel_mps2)

    def sent_command(self, speed_mps: float) -> tuple[float, float | None]:
        """The commanded speed and acceleration the host reports in STATUS."""
        command = self.command
        last = self.services.last_command
        sent: tuple[float, float] | None = None
        if last is not None:
            sent = max(last.speed_mps, 0.0), speed_loop_accel_mps2(
                last.speed_mps, speed_mps, last.max_accel_mps2, last.decel_limit_mps2, self.params.speed_gain_per_s)
        if command is not None and not command.uses_acc and command.accel_mps2 is not None:
            law = max(command.speed_mps, 0.0), command.accel_mps2
            # the forward-collision guard lowered the last command below the law's: the vehicle
            # brakes as the guard says, and the members behind must hear that, not the law
            if sent is not None and last.speed_mps < self._previous_law_speed_mps - 0.01 and sent[1] < law[1]:
                return sent
            return law
        if sent is None:
            return max(speed_mps, 0.0), None
        return sent
