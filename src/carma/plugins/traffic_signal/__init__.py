"""The TrafficSignal plug-in: SPAT/MAP-aware approach to signalized intersections."""

from carma.plugins.traffic_signal.planning import (
    ApproachLimits,
    Decision,
    SignalView,
    decide,
)
from carma.plugins.traffic_signal.plugin import Approach, TrafficSignalPlugin

__all__ = ["Approach", "ApproachLimits", "Decision", "SignalView", "TrafficSignalPlugin", "decide"]
