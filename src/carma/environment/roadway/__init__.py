"""Vehicle Environment.Roadway: every external object in route space, the host's lane
and position, and the host's frame tree.  The node is :mod:`carma.environment.roadway.node`."""

from carma.environment.roadway.errors import RoadwayError
from carma.environment.roadway.space import (
    HostInRoute,
    MapToRoute,
    RoadwayModel,
    RoadwayObject,
    TrackedObject,
)

__all__ = ["HostInRoute", "MapToRoute", "RoadwayError", "RoadwayModel", "RoadwayObject", "TrackedObject"]
