"""The root of carma's exception tree, importable from every layer.

It lives at the top of the package, outside ``core``, so that the lowest layers
(``carma.msgs``, which must not import ``carma.core``) and ``core`` itself derive from the
same base.  ``carma.core.errors`` re-exports it with the runtime's own errors.

Every package defines its own small tree under :class:`CarmaError` and translates
third-party errors at its boundary with ``raise ... from exc``.  The CLI prints
``error: <message>`` for any CarmaError and exits with its ``exit_code``.
"""

from __future__ import annotations

__all__ = ["CarmaError"]


class CarmaError(Exception):
    """Base of every error carma raises on purpose."""

    #: Process exit status the CLI uses when this error ends a command.
    exit_code: int = 1
