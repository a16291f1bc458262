"""RSU signal controller: fixed-time and actuated timing, SPAT and MAP broadcast.

The infrastructure app ``signal_controller`` (:func:`add_signal_controller`); the node is
:class:`~carma.infrastructure.signal_controller.node.SignalControllerNode`, the timing
logic :class:`~carma.infrastructure.signal_controller.timing.SignalTiming`.
"""

from carma.infrastructure.signal_controller.node import (
    LaneSpec,
    SignalControllerNode,
    add_signal_controller,
)
from carma.infrastructure.signal_controller.timing import (
    GroupTiming,
    PhaseSpec,
    SignalTiming,
)

__all__ = ["GroupTiming", "LaneSpec", "PhaseSpec", "SignalControllerNode", "SignalTiming", "add_signal_controller"]
