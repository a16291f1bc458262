"""The CooperativeMerge plug-in: merge from an on-ramp under an RSU ramp meter (see :mod:`.plugin`)."""

from carma.plugins.cooperative_merge.plugin import (
    CooperativeMergeParams,
    CooperativeMergePlugin,
    MergeState,
    RampMeterManeuver,
)

__all__ = ["CooperativeMergeParams", "CooperativeMergePlugin", "MergeState", "RampMeterManeuver"]
