"""What the platooning plug-in tells the UI, the report and recordings.

:class:`PlatoonReporter` publishes the host's view of its platoon (``PlatooningInfo``, on
``platooning/info`` under the guidance namespace, every STATUS period) and one
``PlatoonEvent`` per negotiation step, join, departure, loss and fallback (on
``platooning/events``; the names are :data:`EVENTS`).  It reads the negotiator's transition
history and loss log incrementally, so every transition is reported exactly once.
"""

from __future__ import annotations

import math
from typing import Any

from carma import msgs as _msgs
from carma.msgs import carma_msgs, std_msgs
from carma.plugins.platooning.negotiation import PlatoonNegotiator, PlatoonState

__all__ = ["EVENTS", "PlatoonReporter"]

#: Event names on the events topic.
EVENTS = ("join_requested", "join_accepted", "join_rejected", "join_timed_out", "joined", "join_failed",
          "joiner_accepted", "joiner_rejected", "joiner_arrived", "joiner_wait_ended", "left", "promoted",
          "platoon_lost", "member_lost", "member_departed", "fallback_started", "fallback_ended")
#: State-machine events -> event names (JOIN_ACKED is reported from the negotiation outcome).
_TRANSITION_EVENTS = {"JOIN_FAILED": "join_failed", "JOINED": "joined", "ACCEPTED_JOINER": "joiner_accepted",
                      "JOINER_ARRIVED": "joiner_arrived", "WAIT_ENDED": "joiner_wait_ended", "LEAVE": "left",
                      "PROMOTED": "promoted", "PLATOON_LOST": "platoon_lost"}
_STATE_CODES = {PlatoonState.STANDBY: carma_msgs.PlatooningInfo.STANDBY,
                PlatoonState.LEADER: carma_msgs.PlatooningInfo.LEADER,
                PlatoonState.LEADER_WAITING: carma_msgs.PlatooningInfo.LEADER_WAITING,
                PlatoonState.CANDIDATE_FOLLOWER: carma_msgs.PlatooningInfo.CANDIDATE_FOLLOWER,
                PlatoonState.FOLLOWER: carma_msgs.PlatooningInfo.FOLLOWER}


class PlatoonReporter:
    """Publishes PlatooningInfo and PlatoonEvent through the plug-in's pub/sub (None: silent)."""

    def __init__(self, pubsub: Any, size_limit: int, time_gap_s: float) -> None:
        self._info_pub = pubsub.publisher(carma_msgs.PlatooningInfo, "platooning/info") if pubsub else None
        self._event_pub = pubsub.publisher(carma_msgs.PlatoonEvent, "platooning/events") if pubsub else None
        self.size_limit = size_limit
        self.time_gap_s = time_gap_s
        self._history_seen = 0
        self._lost_seen = 0

    def start(self, negotiator: PlatoonNegotiator) -> None:
        """A new negotiator: report from its current history on."""
        self._history_seen = len(negotiator.machine.history)
        self._lost_seen = len(negotiator.log.lost)

    def event(self, at_s: float, event: str, platoon_id: str, other_id: str = "", detail: str = "") -> None:
        if self._event_pub is not None:
            self._event_pub.publish(carma_msgs.PlatoonEvent(header=std_msgs.Header(stamp=_msgs.stamp(at_s)),
                                                            event=event, platoon_id=platoon_id,
                                                            other_id=other_id, detail=detail[:200]))

    def sync(self, negotiator: PlatoonNegotiator) -> list[str]:
        """Report the transitions and member losses since the last call; returns the lost ids."""
        history = negotiator.machine.history
        for record in history[self._history_seen:]:
            name = _TRANSITION_EVENTS.get(record.event.name)
            if name is not None:
                self.event(record.at_s, name, negotiator.platoon_id, "", record.detail)
        self._history_seen = len(history)
        lost = negotiator.log.lost[self._lost_seen:]
        for at_s, member in lost:
            self.event(at_s, "member_lost", negotiator.platoon_id, member, "no STATUS within the member timeout")
        self._lost_seen = len(negotiator.log.lost)
        return [member for _, member in lost]

    def info(self, now: float, negotiator: PlatoonNegotiator | None, *, radar_gap_m: float | None,
             cmd_speed_mps: float, accel_mps2: float | None, following_id: str, cacc_active: bool | None,
             desired_gap_m: float | None, data_age_s: float | None) -> None:
        """Publish the host's view (``cacc_active`` None: the host is not following)."""
        if self._info_pub is None:
            return
        msg = carma_msgs.PlatooningInfo(header=std_msgs.Header(stamp=_msgs.stamp(now)))
        msg.size_limit = self.size_limit
        msg.time_gap_s = self.time_gap_s
        msg.actual_gap_m = radar_gap_m if radar_gap_m is not None else math.nan
        msg.desired_gap_m = desired_gap_m if desired_gap_m is not None else math.nan
        msg.data_age_s = data_age_s if data_age_s is not None else math.nan
        if negotiator is not None:
            roster = negotiator.roster
            msg.state = _STATE_CODES[negotiator.state]
            msg.platoon_id = negotiator.platoon_id
            msg.leader_id = negotiator.leader_id
            msg.members = [m.static_id for m in roster.members]
            msg.size = roster.size
            msg.host_position = roster.position(negotiator.host_static_id) or 0
            msg.host_cmd_speed_mps = cmd_speed_mps
            msg.host_accel_cmd_mps2 = accel_mps2 if accel_mps2 is not None else math.nan
        if cacc_active is not None:
            msg.following_id = following_id
            msg.cacc_active = cacc_active
            msg.fallback = not cacc_active
        self._info_pub.publish(msg)
