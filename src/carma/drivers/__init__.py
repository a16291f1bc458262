"""The drivers layer: the driver contract, the registry and the simulated drivers.

Public surface (imported lazily, so ``carma.drivers.registry`` stays cheap)::

    from carma.drivers import Driver, DriverParams, StreamSpec, DriverState
    from carma.drivers import load_driver, available_drivers, DriverSpec, start_driver

Every driver publishes ``carma_msgs/DriverStatus`` at 1 Hz on ``/<vehicle>/drivers/discovery``,
answers ``~/get_status`` and ``~/get_api``, runs a POST when activated and derives its health
from the freshness of its declared device streams (see :mod:`carma.drivers.base`).
"""

from __future__ import annotations


from carma.core.lazy import lazy_exports

__all__ = [
    "Driver",
    "DriverParams",
    "DriverSpec",
    "DriverState",
    "HealthMonitor",
    "StreamSpec",
    "available_drivers",
    "load_driver",
    "start_driver",
    "start_drivers",
]

_WHERE = {
    "Driver": "carma.drivers.base",
    "DriverParams": "carma.drivers.base",
    "DriverState": "carma.drivers.health",
    "HealthMonitor": "carma.drivers.health",
    "StreamSpec": "carma.drivers.health",
    "available_drivers": "carma.drivers.registry",
    "load_driver": "carma.drivers.registry",
    "DriverSpec": "carma.drivers.launch",
    "start_driver": "carma.drivers.launch",
    "start_drivers": "carma.drivers.launch",
}


__getattr__, __dir__ = lazy_exports(__name__, _WHERE, __all__)
