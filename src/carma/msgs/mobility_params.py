"""The ``KIND|KEY:value,KEY:value`` parameter strings CARMA v2's mobility messages carry
(platooning STATUS/INFO, cooperative merge INFO/MERGE/COMMAND/STATUS, ...): one splitter,
so that every strategy reads them the same way and names the same faults."""

from __future__ import annotations

__all__ = ["MobilityParamsError", "split_params"]


class MobilityParamsError(ValueError):
    """A parameter string is malformed; the message names the field (callers prefix the kind)."""


def split_params(text: object, prefix: str, keys: tuple[str, ...],
                 optional_last: str | None = None) -> dict[str, str]:
    """The values of ``<prefix>KEY:v,KEY:v,...``, keys exactly ``keys`` in order (plus
    ``optional_last`` if present); raises :class:`MobilityParamsError` otherwise."""
    if not isinstance(text, str):
        raise MobilityParamsError(f"expected a string, got {type(text).__name__} {text!r:.80}")
    if not text.startswith(prefix):
        raise MobilityParamsError(f"expected prefix {prefix!r}: got {text!r:.120}, not starting {prefix!r}")
    parts = text[len(prefix):].split(",")
    allowed = keys + ((optional_last,) if optional_last else ())
    if not len(keys) <= len(parts) <= len(allowed):
        raise MobilityParamsError(f"expected fields {','.join(allowed)} in {text!r:.120}")
    values: dict[str, str] = {}
    for key, part in zip(allowed, parts):
        name, sep, value = part.partition(":")
        if not sep or name != key:
            raise MobilityParamsError(f"field {key} expected, found {part!r} in {text!r:.120}")
        values[key] = value
    return values
