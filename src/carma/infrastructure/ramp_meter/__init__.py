"""RSU ramp meter: cooperative merge from an on-ramp (CARMA v2's Standby / Holding / Commanding).

The infrastructure app ``ramp_meter`` (:func:`add_ramp_meter`); the node is
:class:`~carma.infrastructure.ramp_meter.node.RampMeterNode`, the transport-free logic
:class:`~carma.infrastructure.ramp_meter.meter.RampMeter`, the message strings
:mod:`carma.msgs.cooperative_merge`.  See docs/COOPERATIVE_MERGE.md.
"""

from carma.infrastructure.ramp_meter.meter import (
    MainlineVehicle,
    MeterConfig,
    MeterState,
    PlatoonRear,
    RampMeter,
    travel_time_s,
)
from carma.infrastructure.ramp_meter.node import (
    RampMeterNode,
    RampMeterParams,
    add_ramp_meter,
)

__all__ = ["MainlineVehicle", "MeterConfig", "MeterState", "PlatoonRear", "RampMeter", "RampMeterNode",
           "RampMeterParams", "add_ramp_meter", "travel_time_s"]
