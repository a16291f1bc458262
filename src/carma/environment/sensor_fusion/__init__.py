"""Sensor fusion: the host's own state and a list of tracked neighbours, in SI units.

The pure core has no runtime dependency:

* :class:`MultiObjectTracker` (:mod:`.tracker`) fuses radar scans and BSMs into tracks
  with static ids (constant-velocity Kalman filters in the map frame, :mod:`.kalman`;
  chi-square gating, Hungarian assignment, M-of-N confirmation, BSM-id binding); its
  parameters, counters and track records are :mod:`.tracks`, its measurement models
  :mod:`.measurement`;
* :class:`HostStateEstimator` fuses CAN and GNSS into the host state through
  :class:`HostFilter` (:mod:`.host_filter`), an extended Kalman filter over map-frame
  position, speed, acceleration, wheel-speed scale, heading and heading rate (dead
  reckoning between fixes, innovation gating, coasting through dropouts, out-of-order
  replay); its parameters and observation records are :mod:`.host_observations`;
* :mod:`.units` normalises device units to SI.

The node is :class:`carma.environment.sensor_fusion.node.SensorFusionNode` (imported from
its module, so the core stays free of the runtime and message loader).
"""

from carma.environment.sensor_fusion.errors import (
    FusionConfigError,
    FusionInputError,
    SensorFusionError,
    UnitError,
)
from carma.environment.sensor_fusion.host_filter import HostEstimatorConfig, HostFilter
from carma.environment.sensor_fusion.host_state import (
    HostEstimate,
    HostEstimatorStats,
    HostStateEstimator,
)
from carma.environment.sensor_fusion.inputs import (
    BsmReport,
    CanReading,
    GnssReading,
    HostPose,
    RadarDetection,
    RadarMount,
    RadarScan,
)
from carma.environment.sensor_fusion.measurement import V2xNoise, V2xObservation, v2x_observation
from carma.environment.sensor_fusion.tracker import (
    SOURCE_RADAR,
    SOURCE_V2X,
    MultiObjectTracker,
    TrackedObject,
    TrackerConfig,
    TrackerStats,
)
from carma.environment.sensor_fusion.units import normalise, normalise_variance

__all__ = [
    "SOURCE_RADAR",
    "SOURCE_V2X",
    "BsmReport",
    "CanReading",
    "FusionConfigError",
    "FusionInputError",
    "GnssReading",
    "HostEstimate",
    "HostEstimatorConfig",
    "HostEstimatorStats",
    "HostFilter",
    "HostPose",
    "HostStateEstimator",
    "MultiObjectTracker",
    "RadarDetection",
    "RadarMount",
    "RadarScan",
    "SensorFusionError",
    "TrackedObject",
    "TrackerConfig",
    "TrackerStats",
    "UnitError",
    "V2xNoise",
    "V2xObservation",
    "normalise",
    "normalise_variance",
    "v2x_observation",
]
