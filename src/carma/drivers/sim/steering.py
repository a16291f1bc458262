"""The fake steering driver (capability ``lat_controller``).

CARMA v2 automates only longitudinal control.  Guidance still sends lateral commands to
a lateral controller, so that it cannot tell a human from an actuator; this driver turns
each ``carma_msgs/LateralControl`` on ``/<vehicle>/drivers/steering/cmd`` into an
operator instruction (``carma_msgs/UiInstruction`` on ``/<vehicle>/ui/instructions``),
e.g. "change lane left" with ``ACTION_LANE_CHANGE_LEFT``, which the Operator UI shows and
the simulated human obeys.  It is a driver like any other, and is used unchanged on a
real vehicle (its device is the operator).

Guidance repeats commands at its control rate; :class:`LaneChangeInstructor` issues an
instruction when the commanded maneuver changes and repeats an unfinished lane change
every ``reissue_period_s``, so the operator is neither flooded nor forgotten.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

from carma.drivers.errors import DriverConfigError
from carma.drivers.sim.base import SimDriver, SimDriverParams
from carma.msgs import carma_msgs, header

__all__ = ["Instruction", "LaneChangeInstructor", "FakeSteeringDriver", "FakeSteeringParams"]

_LC, _UI = carma_msgs.LateralControl, carma_msgs.UiInstruction
KEEP_LANE, CHANGE_LANE_LEFT, CHANGE_LANE_RIGHT = _LC.KEEP_LANE, _LC.CHANGE_LANE_LEFT, _LC.CHANGE_LANE_RIGHT
ACTION_NONE, ACTION_LEFT, ACTION_RIGHT = _UI.ACTION_NONE, _UI.ACTION_LANE_CHANGE_LEFT, _UI.ACTION_LANE_CHANGE_RIGHT
UI_INFO, UI_NO_ACK_REQUIRED = _UI.INFO, _UI.NO_ACK_REQUIRED

_TEXT = {KEEP_LANE: "keep lane", CHANGE_LANE_LEFT: "change lane left", CHANGE_LANE_RIGHT: "change lane right"}
_ACTION = {KEEP_LANE: ACTION_NONE, CHANGE_LANE_LEFT: ACTION_LEFT, CHANGE_LANE_RIGHT: ACTION_RIGHT}


@dataclass(frozen=True, slots=True)
class Instruction:
    """An operator instruction to show."""

    type: int
    action: int
    text: str


class LaneChangeInstructor:
    """Lateral commands -> operator instructions, deduplicated (pure; time passed in)."""

    def __init__(self, reissue_period_s: float) -> None:
        if not (math.isfinite(reissue_period_s) and reissue_period_s > 0.0):
            raise DriverConfigError(f"steering: reissue_period_s must be > 0, got {reissue_period_s!r}")
        self._reissue_s = reissue_period_s
        self._current: tuple[int, int] | None = None
        self._issued_s = -math.inf

    def on_command(self, maneuver: int, target_lane: int, now: float) -> Instruction | None:
        """The instruction to issue for this command, or None if the operator already has it."""
        if maneuver not in _TEXT:
            raise DriverConfigError(f"steering command: unknown maneuver {maneuver!r} (expected 0, 1 or 2)")
        key = (maneuver, target_lane)
        previous = self._current
        if key == previous and (maneuver == KEEP_LANE or now - self._issued_s < self._reissue_s):
            return None
        self._current = key
        if maneuver == KEEP_LANE:
            if previous is None or previous[0] == KEEP_LANE:
                return None  # nothing was asked of the operator: say nothing
            self._issued_s = now
            return Instruction(UI_INFO, ACTION_NONE, _TEXT[KEEP_LANE])
        self._issued_s = now
        return Instruction(UI_NO_ACK_REQUIRED, _ACTION[maneuver], _TEXT[maneuver])


@dataclass
class FakeSteeringParams(SimDriverParams):
    reissue_period_s: float = field(default=3.0, metadata={"min": 0.1, "unit": "s",
                                    "help": "repeat an unfinished lane-change instruction this often"})
    cmd_topic: str = "steering/cmd"
    ui_topic: str = field(default="", metadata={"help": "default: /<vehicle_id>/ui/instructions"})


class FakeSteeringDriver(SimDriver):
    """Lateral controller that delegates steering to the human operator."""

    Params = FakeSteeringParams
    capabilities = ("lat_controller",)
    default_device_name = "steering"

    def setup_device(self) -> None:
        p = self.params
        self._instructor = LaneChangeInstructor(p.reissue_period_s)
        self._ui_pub = self.create_publisher(carma_msgs.UiInstruction,
                                             p.ui_topic or f"/{self.vehicle_id}/ui/instructions")
        self.create_api_subscription(carma_msgs.LateralControl, p.cmd_topic, self._on_command)

    def post_device(self) -> str:
        return f"operator instructions on {self._ui_pub.topic}"

    def _on_command(self, msg: Any) -> None:
        try:
            instruction = self._instructor.on_command(int(msg.maneuver), int(msg.target_lane), self.now())
        except DriverConfigError as exc:
            self.log.warn(f"rejected command: {exc}")
            return
        if instruction is None or not self.device_delivers:
            return
        self.log.info(f"instructing the operator: {instruction.text}")
        self._ui_pub.publish(carma_msgs.UiInstruction(
            header=header(self.now()), type=instruction.type, action=instruction.action,
            source=self.fqn, msg=instruction.text,
        ))
