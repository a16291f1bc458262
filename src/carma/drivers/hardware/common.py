"""What every hardware driver shares: bad-input counting, CAN bus opening, DBC signal maps.

* :class:`InputErrorCounter` -- malformed device input (a CAN frame with the wrong DLC, an
  NMEA sentence with a bad checksum, a garbage UDP datagram) is *counted and dropped*,
  never raised; each kind is logged at most once per ``log_interval_s`` with how many
  arrived since the last line and the latest example, so a babbling device cannot flood
  the log or stall the executor.
* :class:`CanBusConfig` / :func:`open_can_bus` -- any python-can interface by
  configuration (``socketcan`` on a vehicle, ``virtual`` in tests, ``socketcand`` to a
  remote bus over TCP, a vendor adapter), opened with a one-line :class:`DeviceError`.
* :class:`SignalRef` / :class:`DbcSignalMap` -- which DBC message and signal carries a
  quantity, its scale, offset and (for flags) which values mean "true".  Every reference is
  checked against the DBC when the driver is configured, so a typo in a signal name is a
  :class:`DriverConfigError` naming the key, not silence on the road.
* :func:`resolve_config_path` -- DBC files named relative to the shipped vehicle
  directory (``carma/data/vehicles``) or the working directory.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

from carma.core.vehicle import VEHICLES_DIR
from carma.drivers.errors import DeviceError, DriverConfigError

__all__ = ["InputErrorCounter", "CanBusConfig", "open_can_bus", "SignalRef", "DbcSignalMap",
           "load_dbc", "resolve_config_path", "expected_rate_hz"]


# ------------------------------------------------------------------- bad input

class InputErrorCounter:
    """Counts malformed device input by kind and logs each kind at most once per interval.

    ``log`` is called with one line (the driver's ``log.warn``).  Time is passed in, so the
    counter works on any clock.  :attr:`totals` keeps the counts since start-up (what a
    test or a diagnostics page reads); :meth:`last_seen_s` says when the latest bad input
    arrived (what a driver uses to report DEGRADED while a device is sending garbage).
    """

    def __init__(self, what: str, log: Callable[[str], None], log_interval_s: float = 5.0) -> None:
        if not (math.isfinite(log_interval_s) and log_interval_s > 0.0):
            raise DriverConfigError(f"{what}: log_interval_s must be > 0, got {log_interval_s!r}")
        self.what = what
        self._log = log
        self.log_interval_s = float(log_interval_s)
        self.totals: dict[str, int] = {}
        self._pending: dict[str, int] = {}
        self._last_log_s: dict[str, float] = {}
        self._last_s: dict[str, float] = {}
        self.lines_logged = 0

    def count(self, kind: str, detail: str, now: float) -> None:
        """One bad input of ``kind`` (``detail``: a short description of the latest one)."""
        self.totals[kind] = self.totals.get(kind, 0) + 1
        self._pending[kind] = self._pending.get(kind, 0) + 1
        self._last_s[kind] = now
        last = self._last_log_s.get(kind)
        if last is None or now - last >= self.log_interval_s:
            n = self._pending.pop(kind)
            since = "" if last is None else f" in the last {now - last:.1f} s"
            self._log(f"{self.what}: {n} {kind.replace('_', ' ')}{since}, dropped (latest: {detail})")
            self._last_log_s[kind] = now
            self.lines_logged += 1

    @property
    def total(self) -> int:
        """Bad inputs of every kind since start-up."""
        return sum(self.totals.values())

    def last_seen_s(self, kinds: Iterable[str] | None = None) -> float | None:
        """When the latest bad input (of ``kinds``, default any) arrived, or None."""
        times = [t for k, t in self._last_s.items() if kinds is None or k in kinds]
        return max(times) if times else None


# --------------------------------------------------------------------- CAN bus

@dataclass(frozen=True)
class CanBusConfig:
    """A python-can bus.  ``options`` are the interface's own keyword arguments (e.g.
    ``host``/``port`` for ``socketcand``, ``receive_own_messages`` for ``virtual``)."""

    interface: str = field(default="socketcan", metadata={
        "help": "python-can interface: socketcan (a vehicle), virtual (tests), socketcand, pcan, kvaser, ..."})
    channel: str = field(default="can0", metadata={"help": "interface channel, e.g. can0 or a virtual bus name"})
    bitrate: int | None = field(default=None, metadata={
        "min": 10000, "max": 8000000, "unit": "bit/s",
        "help": "set by the adapter for USB interfaces; socketcan takes it from 'ip link'"})
    fd: bool = False
    options: dict[str, Any] = field(default_factory=dict)

    def describe(self) -> str:
        return f"{self.interface}:{self.channel}"


def open_can_bus(config: CanBusConfig, receive_own_messages: bool = False) -> Any:
    """A ``can.BusABC`` for ``config``; a :class:`DeviceError` naming the bus if it cannot open."""
    try:
        import can
    except ImportError as exc:  # pragma: no cover - python-can is a dependency
        raise DeviceError(f"python-can is not installed: {exc}") from exc
    kwargs: dict[str, Any] = dict(config.options)
    if config.bitrate is not None:
        kwargs["bitrate"] = config.bitrate
    if config.fd:
        kwargs["fd"] = True
    if config.interface == "virtual":
        kwargs.setdefault("receive_own_messages", receive_own_messages)
    try:
        return can.Bus(interface=config.interface, channel=config.channel, **kwargs)
    except (can.CanError, OSError, ValueError, ImportError, NotImplementedError) as exc:
        raise DeviceError(f"cannot open CAN bus {config.describe()}: {type(exc).__name__}: {exc}") from exc


# ----------------------------------------------------------------------- DBC

def resolve_config_path(path: str, what: str) -> Path:
    """``path`` as given if absolute; else in the shipped vehicle directory if it is there,
    else relative to the working directory.  DriverConfigError if none exists."""
    given = Path(path).expanduser()
    candidates = [given] if given.is_absolute() else [VEHICLES_DIR / given, Path.cwd() / given]
    for candidate in candidates:
        if candidate.is_file():
            return candidate
    tried = ", ".join(str(c) for c in candidates)
    raise DriverConfigError(f"{what}: file {path!r} not found (looked at {tried})")


_DBC_CACHE: dict[tuple[str, float, bool], Any] = {}


def load_dbc(path: str, what: str, strict: bool = True) -> Any:
    """The cantools database in ``path`` (see :func:`resolve_config_path`), parsed once per
    process and file version; DriverConfigError naming ``what`` if it does not parse.
    ``strict`` refuses overlapping or out-of-frame signals (cantools' check); some OEM files
    need it off."""
    import cantools

    resolved = resolve_config_path(path, what)
    key = (str(resolved), resolved.stat().st_mtime, strict)
    db = _DBC_CACHE.get(key)
    if db is None:
        try:
            db = cantools.database.load_file(str(resolved), strict=strict)
        except Exception as exc:  # noqa: BLE001 - cantools raises many kinds; all mean "bad file"
            raise DriverConfigError(f"{what}: cannot load DBC {resolved}: {type(exc).__name__}: {exc}") from exc
        _DBC_CACHE[key] = db
    return db


@dataclass(frozen=True)
class SignalRef:
    """Where one quantity is on the bus: ``value = decoded_signal * scale + offset``.

    The decoded signal is the DBC's physical value (its own factor and offset applied);
    ``scale``/``offset`` convert it to what the driver publishes (e.g. 0.01 for a pedal in
    percent to a 0..1 position, -1 for an azimuth that the radar counts clockwise).  For a
    flag, ``true_values`` lists the decoded values meaning true (empty: any non-zero value).
    """

    message: str
    signal: str
    scale: float = 1.0
    offset: float = 0.0
    true_values: list[float] = field(default_factory=list)

    def __post_init__(self) -> None:
        if not self.message or not self.signal:
            raise ValueError("message and signal must both be named")
        if not (math.isfinite(self.scale) and math.isfinite(self.offset)) or self.scale == 0.0:
            raise ValueError(f"scale must be finite and non-zero and offset finite, got "
                             f"scale {self.scale!r}, offset {self.offset!r}")

    def value(self, decoded: Mapping[str, Any]) -> float:
        return float(decoded[self.signal]) * self.scale + self.offset

    def flag(self, decoded: Mapping[str, Any]) -> bool:
        raw = float(decoded[self.signal])
        return raw in self.true_values if self.true_values else raw != 0.0


class DbcSignalMap:
    """A set of :class:`SignalRef` checked against one DBC, indexed for decoding.

    ``refs`` maps a quantity name (as the config spells it, e.g. ``wheel_speed``) to its
    reference; errors read ``<owner>: key '<key>.<quantity>.signal': ...``.
    """

    def __init__(self, db: Any, refs: Mapping[str, SignalRef | None], owner: str, key: str) -> None:
        self.db = db
        self.refs: dict[str, SignalRef] = {}
        self.messages: dict[str, Any] = {}
        for quantity, ref in refs.items():
            if ref is None:
                continue
            path = f"{key}.{quantity}" if key else quantity
            try:
                message = db.get_message_by_name(ref.message)
            except KeyError:
                known = ", ".join(sorted(m.name for m in db.messages)[:12])
                raise DriverConfigError(f"{owner}: key '{path}.message': no message {ref.message!r} in the DBC "
                                        f"(messages: {known})") from None
            names = [s.name for s in message.signals]
            if ref.signal not in names:
                raise DriverConfigError(f"{owner}: key '{path}.signal': message {ref.message!r} has no signal "
                                        f"{ref.signal!r} (signals: {', '.join(names)})")
            self.refs[quantity] = ref
            self.messages[ref.message] = message

    def by_message(self) -> dict[str, list[tuple[str, SignalRef]]]:
        """Message name -> the (quantity, ref) pairs it carries."""
        out: dict[str, list[tuple[str, SignalRef]]] = {}
        for quantity, ref in self.refs.items():
            out.setdefault(ref.message, []).append((quantity, ref))
        return out


def expected_rate_hz(message: Any, configured: Mapping[str, float], owner: str,
                     key: str = "message_rates_hz") -> float:
    """A message's nominal rate: configured (``message_rates_hz``), else the DBC's cycle
    time (``GenMsgCycleTime``); DriverConfigError naming the message if neither is known."""
    if message.name in configured:
        rate = float(configured[message.name])
        if not (math.isfinite(rate) and rate > 0.0):
            raise DriverConfigError(f"{owner}: key '{key}.{message.name}': rate must be > 0 Hz, got {rate!r}")
        return rate
    cycle_ms = getattr(message, "cycle_time", None)
    if cycle_ms:
        return 1000.0 / float(cycle_ms)
    raise DriverConfigError(f"{owner}: message {message.name!r} has no cycle time in the DBC "
                            f"(GenMsgCycleTime); set key '{key}.{message.name}' in Hz")
