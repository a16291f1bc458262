"""Import an object named by a ``"package.module:Attribute"`` target.

Drivers, guidance plug-ins and launch-file nodes are all named this way; each registry
wraps :class:`TargetError` in its own error type so the user reads one line naming the
driver, plug-in or launch entry, the target and the cause.
"""

from __future__ import annotations

import importlib
from typing import Any

from carma.core.errors import CarmaError

__all__ = ["TargetError", "import_target"]


class TargetError(CarmaError):
    """A target is malformed, its module fails to import, or it lacks the attribute."""


def import_target(target: str, base: type | None = None) -> Any:
    """The object ``target`` names; with ``base``, it must be a subclass of it.

    Any exception the module raises while importing becomes a :class:`TargetError`: a
    broken third-party package must not take the caller down.
    """
    module_name, sep, attr = target.partition(":")
    if not sep or not module_name or not attr:
        raise TargetError(f"target {target!r} must look like 'package.module:ClassName'")
    try:
        module = importlib.import_module(module_name)
    except Exception as exc:  # ImportError, or anything the module raises at import
        raise TargetError(f"cannot import module {module_name!r}: {type(exc).__name__}: {exc}") from exc
    obj: Any = module
    for part in attr.split("."):
        try:
            obj = getattr(obj, part)
        except AttributeError:
            raise TargetError(f"module {module_name!r} has no attribute {attr!r}") from None
    if base is not None and not (isinstance(obj, type) and issubclass(obj, base)):
        raise TargetError(f"{target!r} is not a subclass of {base.__module__}.{base.__qualname__}")
    return obj
