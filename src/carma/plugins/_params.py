"""Parameter reading shared by the built-in plug-ins: typed, validated, one-line errors."""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

from carma.guidance.plugins import PluginError


def param_float(params: Mapping[str, Any], key: str, default: float, owner: str,
                minimum: float | None = None, strictly_positive: bool = False) -> float:
    """``params[key]`` as a finite float (``default`` when absent), checked against a bound."""
    raw = params.get(key, default)
    try:
        value = float(raw)
    except (TypeError, ValueError):
        raise PluginError(f"{owner}: parameter {key} must be a number, got {raw!r}") from None
    if not math.isfinite(value):
        raise PluginError(f"{owner}: parameter {key} must be finite, got {raw!r}")
    if strictly_positive and value <= 0.0:
        raise PluginError(f"{owner}: parameter {key} must be > 0, got {raw!r}")
    if minimum is not None and value < minimum:
        raise PluginError(f"{owner}: parameter {key} must be >= {minimum}, got {raw!r}")
    return value


def param_int(params: Mapping[str, Any], key: str, default: int, owner: str, minimum: int = 0) -> int:
    """``params[key]`` as an int (``default`` when absent), at least ``minimum``."""
    raw = params.get(key, default)
    if isinstance(raw, bool) or not isinstance(raw, int):
        raise PluginError(f"{owner}: parameter {key} must be an integer, got {raw!r}")
    if raw < minimum:
        raise PluginError(f"{owner}: parameter {key} must be >= {minimum}, got {raw!r}")
    return raw


def check_known(params: Mapping[str, Any], known: set[str], owner: str) -> None:
    """Refuse parameters the plug-in does not know (typos would otherwise pass silently)."""
    unknown = sorted(set(params) - known)
    if unknown:
        raise PluginError(f"{owner}: unknown parameter(s) {', '.join(unknown)} (known: {', '.join(sorted(known))})")
