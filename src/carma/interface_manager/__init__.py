"""The interface manager: driver discovery, capability queries and health monitoring.

The hardware abstraction layer of CARMA v2: upper layers ask which drivers provide a
capability (``/<vehicle>/interface_manager/get_drivers_with_capability``), connect to them
directly, and learn of readiness and failures from SystemAlerts on ``/<vehicle>/system_alert``.

Public surface::

    from carma.interface_manager import InterfaceManagerNode, InterfaceMonitor, CapabilitySpec
"""

from __future__ import annotations


from carma.core.lazy import lazy_exports

__all__ = [
    "Alert",
    "AlertType",
    "CapabilityHealth",
    "CapabilitySpec",
    "DEFAULT_CAPABILITIES",
    "DriverRecord",
    "ImState",
    "InterfaceManagerNode",
    "InterfaceManagerParams",
    "InterfaceMonitor",
    "parse_capability_table",
]

_WHERE = {
    "Alert": "carma.interface_manager.monitor",
    "AlertType": "carma.interface_manager.monitor",
    "CapabilityHealth": "carma.interface_manager.monitor",
    "DriverRecord": "carma.interface_manager.monitor",
    "ImState": "carma.interface_manager.monitor",
    "InterfaceMonitor": "carma.interface_manager.monitor",
    "CapabilitySpec": "carma.interface_manager.health",
    "DEFAULT_CAPABILITIES": "carma.interface_manager.health",
    "parse_capability_table": "carma.interface_manager.health",
    "InterfaceManagerNode": "carma.interface_manager.node",
    "InterfaceManagerParams": "carma.interface_manager.node",
}


__getattr__, __dir__ = lazy_exports(__name__, _WHERE, __all__)
