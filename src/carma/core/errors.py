"""The runtime's errors, under carma's root error.

:class:`CarmaError` itself is defined in :mod:`carma.errors` (so that ``carma.msgs``, which
must not import ``core``, derives from the same base) and re-exported here:
``carma.core.errors.CarmaError`` is ``carma.errors.CarmaError``.

Every package defines its own small tree under :class:`CarmaError` and translates
third-party errors at its boundary with ``raise ... from exc``.  The CLI prints
``error: <message>`` for any CarmaError and exits with its ``exit_code``.
"""

from __future__ import annotations

from carma.errors import CarmaError

__all__ = [
    "CarmaError",
    "ConfigError",
    "TransportError",
    "EndpointInUse",
    "NoSystemAt",
    "ServiceError",
    "ServiceTimeout",
    "LifecycleError",
    "NameError_",
]


class ConfigError(CarmaError):
    """A configuration file, key or value is wrong.  The message names file, key and reason."""


class TransportError(CarmaError):
    """A transport could not be opened or failed while in use."""


class EndpointInUse(TransportError):
    """The endpoint a process must listen on is taken (another system runs there)."""


class NoSystemAt(TransportError):
    """Nothing answers at the endpoint a tool connects to."""


class ServiceError(CarmaError):
    """A service call failed (no server, handler raised, bad response)."""


class ServiceTimeout(ServiceError):
    """A service call got no response within its timeout."""


class LifecycleError(CarmaError):
    """A lifecycle transition was requested from a state that does not allow it."""


class NameError_(CarmaError):
    """A topic, service or node name is malformed."""
