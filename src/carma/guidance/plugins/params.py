"""Plug-in parameters: a ``Params`` dataclass per plug-in, validated with :mod:`carma.core.params`.

A plug-in declares its parameters as a dataclass in the class attribute ``Params``; field
metadata may carry ``min`` / ``max`` (inclusive bounds), ``choices``, ``unit`` and ``help``,
exactly as for node parameters::

    @dataclass(frozen=True)
    class Params:
        margin_mps: float = field(default=2.0, metadata={"min": 0.0, "unit": "m/s"})

Its section of the guidance configuration (``guidance.plugin_params.<Name>``) is validated
into that dataclass when guidance loads its plug-ins, with the rules every carma
configuration follows: an unknown key, a wrong type or an out-of-range value is refused in
one line naming the file or ``--set`` argument that supplied it, the dotted key and the
reason.  On top of those, a ``float`` field must be finite (``.nan`` / ``.inf`` would slip
past any bound).  The plug-in reads the validated instance as ``self.params``.

A plug-in without ``Params`` gets its section as a read-only mapping and checks it itself.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import types
import typing
from collections.abc import Mapping
from typing import Any

from carma.core.errors import ConfigError
from carma.core.params import validate_params
from carma.guidance.errors import GuidanceConfigError, PluginError, PluginLoadError

__all__ = ["PluginConfigError", "validate_plugin_params", "params_schema"]


class PluginConfigError(GuidanceConfigError, PluginError):
    """A plug-in parameter is unknown, of the wrong type or out of range (a configuration
    mistake: guidance refuses to start rather than run without the plug-in)."""


def params_schema(plugin_cls: type) -> type | None:
    """The plug-in class's ``Params`` dataclass, None when it declares none.

    Raises :class:`PluginLoadError` when ``Params`` is set but is not a dataclass (a broken
    plug-in, not a configuration mistake)."""
    schema = getattr(plugin_cls, "Params", None)
    if schema is None:
        return None
    if not (isinstance(schema, type) and dataclasses.is_dataclass(schema)):
        raise PluginLoadError(f"{plugin_cls.__qualname__}.Params must be a dataclass, got {schema!r}")
    return schema


def validate_plugin_params(plugin_cls: type, name: str, data: Mapping[str, Any] | Any, *,
                           source: str = "", origins: Mapping[str, str] | None = None,
                           prefix: str = "") -> Any:
    """``data`` validated into ``plugin_cls.Params`` (returned unchanged if already one).

    ``source`` names where ``data`` came from when ``origins`` (dotted key -> file or
    argument, as :class:`~carma.core.params.ConfigLayers` keeps them) does not know the key;
    ``prefix`` is where the plug-in's section sits in that configuration (e.g.
    ``guidance.plugin_params.LaneChange``).  Without ``Params`` the section comes back as a
    read-only mapping.  Every error is a one-line :class:`PluginConfigError`.
    """
    schema = params_schema(plugin_cls)
    where = source or f"parameters of guidance plug-in {name!r}"
    if schema is None:
        if data is None:
            return types.MappingProxyType({})
        if not isinstance(data, Mapping):
            raise PluginConfigError(f"{where}: expected a mapping of parameters, got {type(data).__name__}")
        return types.MappingProxyType(dict(data))
    if isinstance(data, schema):
        return data
    try:
        _float_fields(schema)  # resolves the annotations once per class
    except NameError as exc:  # an annotation that does not resolve: the plug-in is broken, not the config
        raise PluginLoadError(f"{plugin_cls.__qualname__}.Params: cannot resolve a field type: {exc}") from exc
    if (data is None or (isinstance(data, Mapping) and not data)) and _all_defaulted(schema):
        # the usual case (no section): exactly what validation of {} gives, without resolving
        # every annotation again per plug-in and vehicle (string annotations are slow to evaluate)
        try:
            params = schema()
        except (TypeError, ValueError):
            pass  # a __post_init__ check: let validate_params word it
        else:
            _check_finite(schema, params, data, where, origins or {}, prefix)
            return params
    try:
        params = validate_params(schema, data if data is not None else {}, where, origins=origins, prefix=prefix)
    except ConfigError as exc:  # re-typed: a plug-in's configuration error is also a PluginError
        if isinstance(exc, PluginConfigError):
            raise
        raise PluginConfigError(str(exc)) from exc
    _check_finite(schema, params, data, where, origins or {}, prefix)
    return params


@functools.cache
def _all_defaulted(schema: type) -> bool:
    """Every init field of ``schema`` has a default (so ``schema()`` is what ``{}`` validates to)."""
    return all(f.default is not dataclasses.MISSING or f.default_factory is not dataclasses.MISSING
               for f in dataclasses.fields(schema) if f.init)


@functools.cache
def _float_fields(schema: type) -> tuple[str, ...]:
    """Names of the ``float`` fields of ``schema`` (resolving annotations is slow: once per class)."""
    hints = typing.get_type_hints(schema)
    return tuple(f.name for f in dataclasses.fields(schema) if hints.get(f.name) is float)


def _check_finite(schema: type, params: Any, data: Any, where: str, origins: Mapping[str, str],
                  prefix: str) -> None:
    for name in _float_fields(schema):
        value = getattr(params, name)
        if isinstance(value, float) and not math.isfinite(value):
            key = f"{prefix}.{name}" if prefix else name
            raise PluginConfigError(f"{_origin(key, origins, where)}: key '{key}': expected a finite number, "
                                    f"got {value}")


def _origin(key: str, origins: Mapping[str, str], default: str) -> str:
    """The layer that set ``key`` or its nearest parent (as core.params reports it)."""
    probe = key
    while probe:
        if probe in origins:
            return origins[probe]
        probe = probe.rpartition(".")[0]
    return default
