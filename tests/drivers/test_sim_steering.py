"""Fake steering: lateral commands become operator instructions."""

from __future__ import annotations

import pytest

from carma.core import Context
from carma.core.node import Node
from carma.drivers.errors import DriverConfigError
from carma.drivers.sim.steering import FakeSteeringDriver, LaneChangeInstructor
from carma.msgs import carma_msgs, header

LC, UI = carma_msgs.LateralControl, carma_msgs.UiInstruction


@pytest.mark.parametrize("maneuver,action,text", [
    (LC.CHANGE_LANE_LEFT, UI.ACTION_LANE_CHANGE_LEFT, "change lane left"),
    (LC.CHANGE_LANE_RIGHT, UI.ACTION_LANE_CHANGE_RIGHT, "change lane right"),
])
def test_lane_change_becomes_instruction(maneuver: int, action: int, text: str) -> None:
    ins = LaneChangeInstructor(3.0).on_command(maneuver, 1, 0.0)
    assert (ins.type, ins.action, ins.text) == (UI.NO_ACK_REQUIRED, action, text)


def test_repeated_command_is_not_repeated_to_the_operator() -> None:
    inst = LaneChangeInstructor(3.0)
    assert inst.on_command(LC.CHANGE_LANE_LEFT, 1, 0.0) is not None
    assert inst.on_command(LC.CHANGE_LANE_LEFT, 1, 0.1) is None
    assert inst.on_command(LC.CHANGE_LANE_LEFT, 1, 2.9) is None


def test_unfinished_lane_change_is_reissued() -> None:
    inst = LaneChangeInstructor(3.0)
    inst.on_command(LC.CHANGE_LANE_LEFT, 1, 0.0)
    assert inst.on_command(LC.CHANGE_LANE_LEFT, 1, 3.0) is not None


def test_keep_lane_after_a_change_tells_the_operator_once() -> None:
    inst = LaneChangeInstructor(3.0)
    inst.on_command(LC.CHANGE_LANE_LEFT, 1, 0.0)
    done = inst.on_command(LC.KEEP_LANE, 1, 4.0)
    assert (done.type, done.action, done.text) == (UI.INFO, UI.ACTION_NONE, "keep lane")
    assert inst.on_command(LC.KEEP_LANE, 1, 4.1) is None
    assert inst.on_command(LC.KEEP_LANE, 1, 40.0) is None


def test_keep_lane_from_the_start_says_nothing() -> None:
    assert LaneChangeInstructor(3.0).on_command(LC.KEEP_LANE, 0, 0.0) is None


def test_new_target_lane_is_a_new_instruction() -> None:
    inst = LaneChangeInstructor(3.0)
    inst.on_command(LC.CHANGE_LANE_LEFT, 1, 0.0)
    assert inst.on_command(LC.CHANGE_LANE_LEFT, 2, 0.5) is not None


def test_unknown_maneuver_rejected() -> None:
    with pytest.raises(DriverConfigError, match="unknown maneuver 7"):
        LaneChangeInstructor(3.0).on_command(7, 0, 0.0)


class Guidance(Node):
    def on_configure(self) -> None:
        self.instructions: list = []
        self.cmd = self.create_publisher(carma_msgs.LateralControl, "/veh1/drivers/steering/cmd")
        self.create_subscription(carma_msgs.UiInstruction, "/veh1/ui/instructions", self.instructions.append)


def test_node_turns_lane_change_command_into_ui_instruction() -> None:
    ctx = Context.simulated(seed=1)
    g = ctx.add_node(Guidance, "guidance", "/test")
    ctx.add_node(FakeSteeringDriver, "steering", "/veh1/drivers")
    ctx.spin_for(0.5)
    for _ in range(5):  # guidance repeats its command at 10 Hz
        g.cmd.publish(carma_msgs.LateralControl(header=header(ctx.now()), maneuver=LC.CHANGE_LANE_LEFT,
                                                target_lane=1, end_downtrack_m=300.0))
        ctx.spin_for(0.1)
    assert len(g.instructions) == 1
    ins = g.instructions[0]
    assert (ins.action, ins.msg, ins.source) == (UI.ACTION_LANE_CHANGE_LEFT, "change lane left",
                                                 "/veh1/drivers/steering")
