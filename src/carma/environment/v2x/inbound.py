"""Received frames -> internal SI messages, decoded once per distinct payload.

In a simulation every vehicle's Message node hears every other vehicle's BSMs (10 Hz) and
mobility messages: the same bytes reach N-1 parsers in one process a few milliseconds
apart.  Decoding and converting them is a pure function of the bytes except for the
reception stamp (every ``std_msgs/Header`` a converter fills gets the reception time), so
:class:`InboundParser` keeps a small process-wide cache, per codec, of what each payload
became:

* the payload is decoded and converted once; the result is kept as a :class:`Recipe`
  (class, field values, and which fields must be rebuilt), never as a message object;
* every receiver gets its own messages built from the recipe, headers stamped with its
  own reception time: no receiver can see another's edits, and what it gets equals what
  decoding the bytes itself would give (``tests/v2x/test_inbound.py`` checks both);
* a payload that fails to decode or convert fails the same way for every receiver (a
  fresh copy of the error is raised each time);
* TIMs are converted per receiver from the cached decode (their expiry counts from the
  reception time).

The cache is bounded (least recently used first out), so a long run or a real radio
with a stream of distinct payloads does not grow memory.
"""

from __future__ import annotations

import copy
import dataclasses
import threading
import weakref
from collections import OrderedDict
from dataclasses import dataclass
from typing import Any, Callable

import numpy as np

from carma.environment.v2x import convert, tables
from carma.environment.v2x.codec import J2735Codec, default_codec
from carma.environment.v2x.errors import CodecError, ConversionError
from carma.msgs import get_type, header as make_header, is_message

__all__ = ["CONVERTERS", "Decoded", "InboundParser", "Parsed", "Recipe", "cache_stats"]

#: Distinct payloads remembered per codec.  Receivers of one broadcast parse it within the
#: radio latency (milliseconds), so a few hundred entries cover hundreds of vehicles.
CACHE_ENTRIES = 512

#: messageId -> (kind, converter(value, stamp_s)) of the messages the platform consumes
#: (TIMs are handled apart: their conversion depends on the reception time).
CONVERTERS: dict[int, tuple[str, Callable[[dict[str, Any], float], Any]]] = {
    tables.BASIC_SAFETY_MESSAGE: ("bsm", convert.bsm_from_raw),
    tables.SPAT: ("spat", convert.spat_from_raw),
    tables.MAP_DATA: ("map", convert.map_from_raw),
    tables.MOBILITY_REQUEST: ("request", convert.request_from_raw),
    tables.MOBILITY_RESPONSE: ("response", convert.response_from_raw),
    tables.MOBILITY_PATH: ("path", convert.path_from_raw),
    tables.MOBILITY_OPERATION: ("operation", convert.operation_from_raw),
}
MOBILITY_KINDS = frozenset(("request", "response", "path", "operation"))

_Header = get_type("std_msgs/msg/Header")

# how a field of a recipe is rebuilt per copy
_HEADER, _MESSAGE, _MESSAGES, _LEAVES, _LIST, _ARRAY = range(6)


@dataclass
class Parsed:
    """One decoded inbound frame: ``kind`` is bsm, spat, map, tim, request, response, path, operation."""

    kind: str
    messages: list[Any]


class Recipe:
    """How to build a fresh copy of one message: its class, its field values in
    declaration order, and the fields that each copy rebuilds (``std_msgs/Header``
    re-stamped, nested messages, lists, arrays); the other values are immutable scalars
    (numbers, booleans, strings) and are shared."""

    __slots__ = ("cls", "values", "rebuild")

    def __init__(self, msg: Any) -> None:
        cls = type(msg)
        names = [f.name for f in dataclasses.fields(cls)]
        values = [getattr(msg, name) for name in names]
        rebuild: list[tuple[int, int, Any]] = []
        for i, value in enumerate(values):
            if isinstance(value, _Header):
                rebuild.append((i, _HEADER, value.frame_id))
            elif is_message(value):
                rebuild.append((i, _MESSAGE, Recipe(value)))
            elif isinstance(value, list):
                if value and all(is_message(v) for v in value):
                    items = [Recipe(v) for v in value]
                    if all(not r.rebuild and r.cls is items[0].cls for r in items):
                        # flat messages of one type (e.g. trajectory points): values only
                        rebuild.append((i, _LEAVES, (items[0].cls, [r.values for r in items])))
                    else:
                        rebuild.append((i, _MESSAGES, items))
                elif any(is_message(v) for v in value):
                    raise TypeError(f"{cls.__qualname__}.{names[i]} mixes messages and values")
                else:
                    rebuild.append((i, _LIST, tuple(value)))
            elif isinstance(value, np.ndarray):
                frozen = value.copy()
                frozen.flags.writeable = False
                rebuild.append((i, _ARRAY, frozen))
            elif not isinstance(value, (int, float, str, bytes, np.generic)):  # bool is an int
                raise TypeError(f"{cls.__qualname__}.{names[i]}: cannot share a {type(value).__name__}")
        self.cls = cls
        self.values = tuple(values)
        self.rebuild = tuple(rebuild)

    def build(self, stamp_s: float) -> Any:
        """A new message equal to the recorded one, every header stamped ``stamp_s``."""
        if not self.rebuild:
            return self.cls(*self.values)
        values = list(self.values)
        for i, how, item in self.rebuild:
            if how == _HEADER:
                values[i] = make_header(stamp_s, item)
            elif how == _MESSAGE:
                values[i] = item.build(stamp_s)
            elif how == _LEAVES:
                cls, rows = item
                values[i] = [cls(*row) for row in rows]
            elif how == _MESSAGES:
                values[i] = [r.build(stamp_s) for r in item]
            elif how == _LIST:
                values[i] = list(item)
            else:
                values[i] = item.copy()
        return self.cls(*values)


class Decoded:
    """What one payload became: its ``kind`` (None for a message type the platform does
    not consume), and the means to build each receiver's own messages.

    A frame carries one message, except a TIM (one route override per data frame).
    ``recipient`` is the targetStaticId of a mobility message (None for other kinds), so
    that a receiver can drop what is not addressed to it before building its copy.
    """

    __slots__ = ("kind", "recipes", "recipient", "_tim_value", "_error")

    def __init__(self, kind: str | None, recipes: tuple[Recipe, ...] = (), recipient: str | None = None,
                 tim_value: dict[str, Any] | None = None, error: Exception | None = None) -> None:
        self.kind = kind
        self.recipes = recipes
        self.recipient = recipient
        self._tim_value = tim_value
        self._error = error

    def messages(self, now_s: float) -> list[Any]:
        """This receiver's own messages, stamped ``now_s`` (raises the payload's error, if any)."""
        if self._error is not None:
            raise copy.copy(self._error)
        if self._tim_value is not None:
            return convert.tim_to_overrides(self._tim_value, now_s)
        return [r.build(now_s) for r in self.recipes]


class _Cache:
    """A bounded, thread-safe, least-recently-used map payload -> :class:`Decoded`."""

    def __init__(self, entries: int) -> None:
        self.entries = entries
        self._map: OrderedDict[bytes, Decoded] = OrderedDict()
        self._lock = threading.Lock()
        self.hits = 0
        self.misses = 0

    def get(self, payload: bytes) -> Decoded | None:
        with self._lock:
            found = self._map.get(payload)
            if found is not None:
                self._map.move_to_end(payload)
                self.hits += 1
            return found

    def put(self, payload: bytes, decoded: Decoded) -> None:
        with self._lock:
            self.misses += 1
            self._map[payload] = decoded
            if len(self._map) > self.entries:
                self._map.popitem(last=False)

    def __len__(self) -> int:
        return len(self._map)


_CACHES: "weakref.WeakKeyDictionary[J2735Codec, _Cache]" = weakref.WeakKeyDictionary()
_CACHES_LOCK = threading.Lock()


def _cache_for(codec: J2735Codec) -> _Cache:
    with _CACHES_LOCK:
        cache = _CACHES.get(codec)
        if cache is None:
            cache = _CACHES[codec] = _Cache(CACHE_ENTRIES)
        return cache


def cache_stats(codec: J2735Codec | None = None) -> dict[str, int]:
    """Hits, misses and entries of the shared inbound cache of ``codec`` (default: the shared codec)."""
    cache = _cache_for(codec or default_codec())
    return {"hits": cache.hits, "misses": cache.misses, "entries": len(cache)}


class InboundParser:
    """Decodes received frames into internal SI messages; failures raise ``V2xError``.

    Parsers on the same codec share one cache of decoded payloads (see the module
    docstring); every call still returns messages of its own.
    """

    def __init__(self, codec: J2735Codec | None = None) -> None:
        self.codec = codec or default_codec()
        self._cache = _cache_for(self.codec)

    def decode(self, payload: bytes) -> Decoded:
        """What ``payload`` decodes to (from the shared cache when another receiver had it)."""
        found = self._cache.get(payload)
        if found is None:
            found = self._decode(payload)
            self._cache.put(payload, found)
        return found

    def parse(self, payload: bytes, now_s: float) -> Parsed | None:
        """Decode one payload; None for message types the platform does not consume."""
        decoded = self.decode(payload)
        messages = decoded.messages(now_s)
        if decoded.kind is None:
            return None
        return Parsed(decoded.kind, messages)

    def _decode(self, payload: bytes) -> Decoded:
        try:
            frame = self.codec.decode(payload)
            message_id = frame["messageId"]
            if message_id == tables.TRAVELER_INFORMATION:
                # converted per receiver: the overrides expire counting from the reception
                return Decoded("tim", tim_value=frame["value"])
            entry = CONVERTERS.get(message_id)
            if entry is None or not isinstance(frame["value"], dict):
                return Decoded(None)
            kind, fn = entry
            msg = fn(frame["value"], 0.0)  # every header is stamped again per receiver
        except (CodecError, ConversionError) as exc:
            # kept without its traceback (and so without the frames it holds)
            return Decoded(None, error=copy.copy(exc))
        recipient = msg.m_header.recipient_id if kind in MOBILITY_KINDS else None
        return Decoded(kind, (Recipe(msg),), recipient)
