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

The cache is bounded (oldest entry out first), so a long run or a real radio
with a stream of distinct payloads does not grow memory.
"""

from __future__ import annotations

import copy
import dataclasses
import operator
import threading
import weakref
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from carma.environment.v2x import convert, spat_map, tables
from carma.environment.v2x.codec import J2735Codec, default_codec
from carma.environment.v2x.errors import CodecError, ConversionError
from carma.msgs import get_type, is_message, stamp

__all__ = ["CONVERTERS", "Decoded", "InboundParser", "Parsed", "Recipe", "cache_stats"]

#: Distinct payloads remembered per codec.  Receivers of one broadcast parse it within the
#: radio latency (milliseconds), so a few hundred entries cover hundreds of vehicles.
CACHE_ENTRIES = 512

#: messageId -> (kind, converter(value, stamp_s)) of the messages the platform consumes
#: (TIMs are handled apart: their conversion depends on the reception time).
CONVERTERS: dict[int, tuple[str, Callable[[dict[str, Any], float], Any]]] = {
    tables.BASIC_SAFETY_MESSAGE: ("bsm", convert.bsm_from_raw),
    tables.SPAT: ("spat", spat_map.spat_from_raw),
    tables.MAP_DATA: ("map", spat_map.map_from_raw),
    tables.MOBILITY_REQUEST: ("request", convert.request_from_raw),
    tables.MOBILITY_RESPONSE: ("response", convert.response_from_raw),
    tables.MOBILITY_PATH: ("path", convert.path_from_raw),
    tables.MOBILITY_OPERATION: ("operation", convert.operation_from_raw),
}
MOBILITY_KINDS = frozenset(("request", "response", "path", "operation"))

_Header = get_type("std_msgs/msg/Header")
if tuple(_Header.__dataclass_fields__) != ("stamp", "frame_id"):  # built positionally below
    raise ImportError("std_msgs/Header is expected to hold (stamp, frame_id)")

#: the types of the values copies share: immutable (a bool is an int)
_SHARED_TYPES = frozenset((int, float, bool, str, bytes))

# what a field holds, from the class's defaults (how copies rebuild it)
_SCALAR, _HEADER, _MESSAGE, _LIST, _ARRAY = range(5)
# how a recipe rebuilds a field
_R_HEADER, _R_MESSAGE, _R_ROWS, _R_MESSAGES, _R_LIST, _R_ARRAY = range(6)


@dataclass
class Parsed:
    """One decoded inbound frame: ``kind`` is bsm, spat, map, tim, request, response, path, operation."""

    kind: str
    messages: list[Any]


class _Plan:
    """One message class: its field names, a getter of all field values at once (in
    declaration order, the order of the positional constructor), and what each field
    holds (from the class's defaults: scalar, header, nested message, list, array)."""

    __slots__ = ("cls", "flat", "holds", "names", "scalars_of", "special", "values_of")

    def __init__(self, cls: type) -> None:
        names = tuple(f.name for f in dataclasses.fields(cls))
        default = cls()
        holds = []
        for name in names:
            value = getattr(default, name)
            if isinstance(value, _Header):
                holds.append(_HEADER)
            elif is_message(value):
                holds.append(_MESSAGE)
            elif isinstance(value, list):
                holds.append(_LIST)
            elif isinstance(value, np.ndarray):
                holds.append(_ARRAY)
            else:
                holds.append(_SCALAR)
        getter = operator.attrgetter(*names)
        self.cls = cls
        self.names = names
        self.values_of: Callable[[Any], tuple[Any, ...]] = getter if len(names) > 1 else (lambda m: (getter(m),))
        self.holds = tuple(holds)
        self.special = tuple(i for i, h in enumerate(holds) if h != _SCALAR)
        #: only scalars: a copy is the class called on the values
        self.flat = not self.special
        scalar = [i for i, h in enumerate(holds) if h == _SCALAR]
        self.scalars_of: Callable[[tuple[Any, ...]], Any] = (
            (lambda row: row) if self.flat else (lambda row, _i=tuple(scalar): [row[j] for j in _i]))


_PLANS: dict[type, _Plan] = {}


def _plan(cls: type) -> _Plan:
    plan = _PLANS.get(cls)
    if plan is None:
        plan = _PLANS[cls] = _Plan(cls)
    return plan


def _check_shared(plan: _Plan, rows: list[tuple[Any, ...]]) -> None:
    """Raise TypeError unless every scalar field of ``rows`` (value tuples of ``plan``'s
    class) holds an immutable value."""
    scalars_of = plan.scalars_of
    if all(_SHARED_TYPES.issuperset(map(type, scalars_of(row))) for row in rows):
        return
    for row in rows:
        for i, value in enumerate(row):
            if plan.holds[i] == _SCALAR and not isinstance(value, (int, float, str, bytes, np.generic)):
                raise TypeError(f"{plan.cls.__qualname__}.{plan.names[i]}: cannot share a {type(value).__name__}")


class Recipe:
    """How to build a fresh copy of one message: its class, its field values in
    declaration order, and the fields that each copy rebuilds (``std_msgs/Header``
    re-stamped, nested messages, lists, arrays); the other values are immutable scalars
    (numbers, booleans, strings) and are shared.  A value a copy could not share safely
    (anything mutable where the message definition has a scalar) raises TypeError."""

    __slots__ = ("_header_then", "cls", "rebuild", "values")

    def __init__(self, msg: Any) -> None:
        plan = _plan(type(msg))
        values = plan.values_of(msg)
        rebuild: list[tuple[int, int, Any]] = []
        for i in plan.special:
            value, holds = values[i], plan.holds[i]
            if holds == _HEADER:
                if type(value) is not _Header:
                    raise TypeError(f"{plan.cls.__qualname__}.{plan.names[i]}: expected a Header")
                rebuild.append((i, _R_HEADER, value.frame_id))
            elif holds == _MESSAGE:
                if not is_message(value):
                    raise TypeError(f"{plan.cls.__qualname__}.{plan.names[i]}: expected a message")
                rebuild.append((i, _R_MESSAGE, Recipe(value)))
            elif holds == _LIST:
                rebuild.append((i, *_list_recipe(plan, i, value)))
            else:
                frozen = np.array(value, copy=True)
                frozen.flags.writeable = False
                rebuild.append((i, _R_ARRAY, frozen))
        _check_shared(plan, [values])
        self.cls = plan.cls
        self.values = values
        self.rebuild = tuple(rebuild)
        # the common case (a BSM): only the header in front is rebuilt
        only_header = len(rebuild) == 1 and rebuild[0][0] == 0 and rebuild[0][1] == _R_HEADER
        self._header_then = (rebuild[0][2], values[1:]) if only_header else None

    def build(self, stamp_s: float) -> Any:
        """A new message equal to the recorded one, every header stamped ``stamp_s``."""
        if self._header_then is not None:
            frame_id, rest = self._header_then
            return self.cls(_Header(stamp(stamp_s), frame_id), *rest)
        if not self.rebuild:
            return self.cls(*self.values)
        values = list(self.values)
        for i, how, item in self.rebuild:
            if how == _R_HEADER:
                values[i] = _Header(stamp(stamp_s), item)
            elif how == _R_MESSAGE:
                values[i] = item.build(stamp_s)
            elif how == _R_ROWS:
                cls, rows = item
                values[i] = [cls(*row) for row in rows]
            elif how == _R_MESSAGES:
                values[i] = [r.build(stamp_s) for r in item]
            elif how == _R_LIST:
                values[i] = list(item)
            else:
                values[i] = item.copy()
        return self.cls(*values)


def _list_recipe(plan: _Plan, i: int, value: Any) -> tuple[int, Any]:
    """How copies rebuild list field ``i``: rows of one flat message class (e.g. trajectory
    points), messages, or immutable values (strings)."""
    where = f"{plan.cls.__qualname__}.{plan.names[i]}"
    if not isinstance(value, list):
        raise TypeError(f"{where}: expected a list, got a {type(value).__name__}")
    if not value:
        return _R_LIST, ()
    first = type(value[0])
    if all(type(v) is first for v in value) and is_message(value[0]):
        item_plan = _plan(first)
        if item_plan.flat:
            rows = list(map(item_plan.values_of, value))
            _check_shared(item_plan, rows)
            return _R_ROWS, (first, rows)
    if all(is_message(v) for v in value):
        return _R_MESSAGES, [Recipe(v) for v in value]
    if any(is_message(v) for v in value):
        raise TypeError(f"{where} mixes messages and values")
    if not _SHARED_TYPES.issuperset(map(type, value)):
        raise TypeError(f"{where}: cannot share its items")
    return _R_LIST, tuple(value)


class Decoded:
    """What one payload became: its ``kind`` (None for a message type the platform does
    not consume), and the means to build each receiver's own messages.

    A frame carries one message, except a TIM (one route override per data frame).
    ``recipient`` is the targetStaticId of a mobility message (None for other kinds), so
    that a receiver can drop what is not addressed to it before building its copy.
    """

    __slots__ = ("_error", "_tim_value", "kind", "recipe", "recipient")

    def __init__(self, kind: str | None, recipe: Recipe | None = None, recipient: str | None = None,
                 tim_value: dict[str, Any] | None = None, error: Exception | None = None) -> None:
        self.kind = kind
        self.recipe = recipe
        self.recipient = recipient
        self._tim_value = tim_value
        self._error = error

    def messages(self, now_s: float) -> list[Any]:
        """This receiver's own messages, stamped ``now_s`` (raises the payload's error, if any)."""
        if self.recipe is not None:
            return [self.recipe.build(now_s)]
        if self._error is not None:
            raise copy.copy(self._error)
        if self._tim_value is not None:
            return convert.tim_to_overrides(self._tim_value, now_s)
        return []


class _Cache:
    """A bounded map payload -> :class:`Decoded`, oldest entry out first.

    Oldest first rather than least recently used, on purpose: every receiver of a
    broadcast asks within the radio latency of the first, so an entry is only useful
    while it is young, and a lookup stays one dictionary read without a lock (an
    insertion takes the lock).  ``misses`` counts the payloads decoded.
    """

    __slots__ = ("entries", "lock", "map", "misses")

    def __init__(self, entries: int) -> None:
        self.entries = entries
        self.map: dict[bytes, Decoded] = {}
        self.lock = threading.Lock()
        self.misses = 0

    def put(self, payload: bytes, decoded: Decoded) -> None:
        with self.lock:
            self.misses += 1
            entries = self.map
            entries[payload] = decoded
            while len(entries) > self.entries:
                del entries[next(iter(entries))]

    def __len__(self) -> int:
        return len(self.map)


_CACHES: weakref.WeakKeyDictionary[J2735Codec, _Cache] = weakref.WeakKeyDictionary()
_CACHES_LOCK = threading.Lock()


def _cache_for(codec: J2735Codec) -> _Cache:
    with _CACHES_LOCK:
        cache = _CACHES.get(codec)
        if cache is None:
            cache = _CACHES[codec] = _Cache(CACHE_ENTRIES)
        return cache


def cache_stats(codec: J2735Codec | None = None) -> dict[str, int]:
    """Payloads decoded (``misses``) and held (``entries``) by the shared inbound cache of
    ``codec`` (default: the shared codec)."""
    cache = _cache_for(codec or default_codec())
    return {"misses": cache.misses, "entries": len(cache)}


class InboundParser:
    """Decodes received frames into internal SI messages; failures raise ``V2xError``.

    Parsers on the same codec share one cache of decoded payloads (see the module
    docstring); every call still returns messages of its own.
    """

    def __init__(self, codec: J2735Codec | None = None) -> None:
        self.codec = codec or default_codec()
        self._cache = _cache_for(self.codec)
        #: ``cached(payload)``: what another receiver's parse left for these bytes, or None
        #: (a plain dictionary read, for the receive path; :meth:`decode` fills the cache)
        self.cached: Callable[[bytes], Decoded | None] = self._cache.map.get

    def decode(self, payload: bytes) -> Decoded:
        """What ``payload`` decodes to (from the shared cache when another receiver had it)."""
        found = self.cached(payload)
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
        return Decoded(kind, Recipe(msg), recipient)
