"""Infrastructure applications: programs that run on roadside units and servers.

Not in a vehicle: an application is one or more nodes in the namespace of one
infrastructure node (``/<infra id>/``) that talk to vehicles only through that node's
radios (``/<infra id>/drivers/comms/{outbound,inbound}``, the same ``V2xFrame`` topics a
vehicle's Message node uses) and reach their own devices (signal heads, detectors) only
through device-bus topics, as a vehicle's drivers do.  :mod:`carma.infrastructure.app`
is the seam: the application factory signature, the registry of applications (built-ins
plus the ``carma.infrastructure_apps`` entry points) and the launch of an
infrastructure node with its radios and applications.
"""

from carma.infrastructure.app import (
    COMMS_INBOUND,
    COMMS_OUTBOUND,
    ENTRY_POINT_GROUP,
    InfrastructureAppError,
    InfrastructureAppFactory,
    InfrastructureAppRegistry,
    InfrastructureNode,
    check_infrastructure_apps,
    launch_infrastructure,
    load_app,
)

__all__ = [
    "COMMS_INBOUND",
    "COMMS_OUTBOUND",
    "ENTRY_POINT_GROUP",
    "InfrastructureAppError",
    "InfrastructureAppFactory",
    "InfrastructureAppRegistry",
    "InfrastructureNode",
    "check_infrastructure_apps",
    "launch_infrastructure",
    "load_app",
]
