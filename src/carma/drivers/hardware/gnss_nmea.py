"""GNSS receiver driver reading NMEA 0183 from a serial port or a UDP/TCP stream.

Publishes ``carma_msgs/GnssFix`` on ``/<vehicle>/drivers/gnss/fix``, exactly as ``sim_gnss``
does, once per receiver epoch (the sentences that carry one UTC time):

* GGA: position, fix quality, HDOP, altitude (MSL + geoid separation = above the ellipsoid);
* RMC: validity, course and speed over ground (knots);
* VTG: course and speed over ground (used when RMC is absent);
* GST: pseudorange-error statistics: the error ellipse (semi-major, semi-minor, orientation)
  and the altitude sigma give the ENU position covariance; without GST the covariance is
  ``(HDOP * uere_m)^2`` per horizontal axis and ``(vdop_factor * HDOP * uere_m)^2`` up.

Any talker (GP, GN, GL, GA, ...) is accepted.  A sentence whose checksum is wrong or missing
(``require_checksum``), that is not ASCII, or whose fields do not parse is counted and
dropped, logged at most once per ``log_interval_s``; while any arrived within
``bad_input_window_s`` the driver reports DEGRADED.  A receiver that talks but has had no
valid fix for ``stale_fix_s`` (quality 0, RMC status V, or a UTC time that stopped
advancing) is DEGRADED too, and the fix is published with ``STATUS_NO_FIX``.  A receiver
that is silent for five epochs is FAULT (the driver base's stale required stream).

An epoch is published when a sentence of a new UTC time arrives or ``epoch_gap_s`` after
the epoch's last sentence, whichever is first.  Speed is published in knots, the unit NMEA
reports it in (sensor fusion normalises units); the heading is the course over ground,
held with a 180 deg sigma below ``course_min_speed_mps``.  Stamps are the reception time
on the platform's clock (the receiver's UTC time only groups sentences).

Sources (``source``): ``udp://HOST:PORT`` (listen; ``0.0.0.0`` for a receiver on the
network), ``tcp://HOST:PORT`` (connect to a receiver's NMEA server, reconnect every
``reconnect_period_s``), ``serial:///dev/ttyUSB0`` with ``baud_rate`` (pyserial; also a pty).
"""

from __future__ import annotations

import math
import socket
from dataclasses import dataclass, field
from typing import Any
from urllib.parse import urlparse

import numpy as np

from carma.drivers.base import Driver, DriverParams
from carma.drivers.errors import DeviceError, DriverConfigError
from carma.drivers.hardware.common import InputErrorCounter
from carma.drivers.health import StreamSpec
from carma.msgs import carma_msgs, header

__all__ = ["NmeaError", "NmeaSentence", "parse_sentence", "nmea_checksum", "NmeaEpoch", "EpochAssembler",
           "ellipse_covariance_enu", "NmeaGnssParams", "NmeaGnssDriver", "NmeaSource"]

_MAX_LINE_BYTES = 120  # NMEA 0183 allows 82; proprietary sentences run longer
_MPS_PER_KNOT = 1852.0 / 3600.0


class NmeaError(ValueError):
    """A sentence that cannot be used; ``kind`` is the counter it goes to."""

    def __init__(self, kind: str, message: str) -> None:
        super().__init__(message)
        self.kind = kind


def nmea_checksum(body: str) -> int:
    """XOR of the characters between ``$`` and ``*``."""
    value = 0
    for ch in body.encode("ascii"):
        value ^= ch
    return value


@dataclass(frozen=True, slots=True)
class NmeaSentence:
    """A checked sentence: talker (``GN``), type (``GGA``) and its fields."""

    talker: str
    kind: str
    fields: tuple[str, ...]


def parse_sentence(line: bytes | str, require_checksum: bool = True) -> NmeaSentence:
    """Check and split one sentence; raises :class:`NmeaError` (kinds ``bad_checksum_sentences``,
    ``malformed_sentences``)."""
    if isinstance(line, bytes):
        try:
            text = line.decode("ascii")
        except UnicodeDecodeError:
            raise NmeaError("malformed_sentences", f"not ASCII: {line[:24]!r}") from None
    else:
        text = line
    text = text.strip()
    if not text.startswith(("$", "!")) or len(text) < 7:
        raise NmeaError("malformed_sentences", f"not a sentence: {text[:24]!r}")
    body, star, given = text[1:].partition("*")
    if star:
        try:
            expected = int(given[:2], 16)
        except ValueError:
            raise NmeaError("bad_checksum_sentences", f"checksum {given!r} is not hex in {text[:24]!r}") from None
        actual = nmea_checksum(body)
        if len(given) != 2 or actual != expected:
            raise NmeaError("bad_checksum_sentences",
                            f"checksum {given!r}, computed {actual:02X}, in {text[:24]!r}")
    elif require_checksum:
        raise NmeaError("bad_checksum_sentences", f"no checksum in {text[:24]!r}")
    parts = body.split(",")
    address = parts[0]
    if len(address) < 5 or not address.isalnum():
        raise NmeaError("malformed_sentences", f"bad address field {address!r}")
    if address.startswith("P"):  # proprietary: $PXXXX
        return NmeaSentence("P", address[1:], tuple(parts[1:]))
    return NmeaSentence(address[:2], address[2:], tuple(parts[1:]))


def _float(fields: tuple[str, ...], i: int, what: str) -> float | None:
    if i >= len(fields) or fields[i] == "":
        return None
    try:
        value = float(fields[i])
    except ValueError:
        raise NmeaError("malformed_sentences", f"{what} {fields[i]!r} is not a number") from None
    if not math.isfinite(value):
        raise NmeaError("malformed_sentences", f"{what} {fields[i]!r} is not finite")
    return value


def _angle(value: str, hemisphere: str, degree_digits: int, what: str) -> float | None:
    """``ddmm.mmmm`` / ``dddmm.mmmm`` and N/S/E/W to signed degrees."""
    if value == "":
        return None
    try:
        degrees = int(value[:degree_digits])
        minutes = float(value[degree_digits:])
    except ValueError:
        raise NmeaError("malformed_sentences", f"{what} {value!r} is not ddmm.mmmm") from None
    if not 0.0 <= minutes < 60.0:
        raise NmeaError("malformed_sentences", f"{what} {value!r}: minutes out of range")
    result = degrees + minutes / 60.0
    if hemisphere in ("S", "W"):
        result = -result
    elif hemisphere not in ("N", "E"):
        raise NmeaError("malformed_sentences", f"{what} hemisphere {hemisphere!r}")
    limit = 90.0 if degree_digits == 2 else 180.0
    if abs(result) > limit:
        raise NmeaError("malformed_sentences", f"{what} {result:.6f} out of range")
    return result


def _utc_s(value: str) -> float | None:
    """``hhmmss.ss`` to seconds of the day."""
    if value == "":
        return None
    try:
        h, m, s = int(value[0:2]), int(value[2:4]), float(value[4:])
    except ValueError:
        raise NmeaError("malformed_sentences", f"UTC time {value!r} is not hhmmss.ss") from None
    if not (0 <= h < 24 and 0 <= m < 60 and 0.0 <= s < 61.0):
        raise NmeaError("malformed_sentences", f"UTC time {value!r} out of range")
    return h * 3600.0 + m * 60.0 + s


@dataclass
class NmeaEpoch:
    """What the sentences of one UTC time said."""

    utc_s: float | None = None
    latitude_deg: float | None = None
    longitude_deg: float | None = None
    altitude_msl_m: float | None = None
    geoid_separation_m: float = 0.0
    quality: int | None = None      # GGA fix quality (0 = invalid)
    satellites: int = 0
    hdop: float | None = None
    rmc_valid: bool | None = None
    speed_knots: float | None = None
    course_deg: float | None = None
    gst: tuple[float | None, float | None, float | None, float | None, float | None, float | None] | None = None
    sentences: int = 0

    @property
    def has_position(self) -> bool:
        return self.latitude_deg is not None and self.longitude_deg is not None

    @property
    def valid(self) -> bool:
        if self.quality is not None and self.quality == 0:
            return False
        if self.rmc_valid is False:
            return False
        return self.has_position and (self.quality is not None or self.rmc_valid is True)


class EpochAssembler:
    """Groups sentences into epochs by UTC time (pure; the driver feeds it)."""

    def __init__(self) -> None:
        self.pending: NmeaEpoch | None = None

    def add(self, s: NmeaSentence) -> NmeaEpoch | None:
        """Take one sentence; returns the previous epoch when this one starts a new time."""
        f = s.fields
        kind = s.kind
        if kind not in ("GGA", "RMC", "VTG", "GST"):
            return None
        utc = _utc_s(f[0]) if kind in ("GGA", "RMC", "GST") and f else None
        done = None
        if self.pending is not None and utc is not None and self.pending.utc_s is not None \
                and abs(utc - self.pending.utc_s) > 1e-6:
            done, self.pending = self.pending, None
        epoch = self.pending
        if epoch is None:
            epoch = self.pending = NmeaEpoch()
        if utc is not None:
            epoch.utc_s = utc
        epoch.sentences += 1
        if kind == "GGA":
            if len(f) < 11:
                raise NmeaError("malformed_sentences", f"GGA has {len(f)} fields, needs 11")
            epoch.latitude_deg = _angle(f[1], f[2], 2, "GGA latitude")
            epoch.longitude_deg = _angle(f[3], f[4], 3, "GGA longitude")
            quality = _float(f, 5, "GGA quality")
            epoch.quality = int(quality) if quality is not None else 0
            sats = _float(f, 6, "GGA satellites")
            epoch.satellites = int(sats) if sats is not None else 0
            epoch.hdop = _float(f, 7, "GGA HDOP")
            epoch.altitude_msl_m = _float(f, 8, "GGA altitude")
            epoch.geoid_separation_m = _float(f, 10, "GGA geoid separation") or 0.0
        elif kind == "RMC":
            if len(f) < 8:
                raise NmeaError("malformed_sentences", f"RMC has {len(f)} fields, needs 8")
            epoch.rmc_valid = f[1] == "A"
            if f[1] not in ("A", "V"):
                raise NmeaError("malformed_sentences", f"RMC status {f[1]!r}")
            if epoch.latitude_deg is None:
                epoch.latitude_deg = _angle(f[2], f[3], 2, "RMC latitude")
                epoch.longitude_deg = _angle(f[4], f[5], 3, "RMC longitude")
            epoch.speed_knots = _float(f, 6, "RMC speed")
            epoch.course_deg = _float(f, 7, "RMC course")
        elif kind == "VTG":
            if len(f) < 7:
                raise NmeaError("malformed_sentences", f"VTG has {len(f)} fields, needs 7")
            if epoch.speed_knots is None:
                epoch.speed_knots = _float(f, 4, "VTG speed")
            if epoch.course_deg is None:
                epoch.course_deg = _float(f, 0, "VTG course")
        elif kind == "GST":
            if len(f) < 8:
                raise NmeaError("malformed_sentences", f"GST has {len(f)} fields, needs 8")
            epoch.gst = tuple(_float(f, i, "GST field") for i in range(1, 8))  # type: ignore[assignment]
        return done

    def flush(self) -> NmeaEpoch | None:
        done, self.pending = self.pending, None
        return done


def ellipse_covariance_enu(major_m: float, minor_m: float, orientation_deg: float, up_m: float) -> np.ndarray:
    """Row-major 3x3 ENU covariance from a GST error ellipse (orientation of the semi-major
    axis clockwise from true north) and the altitude sigma."""
    theta = math.radians(orientation_deg)
    # semi-major axis direction in (east, north)
    u = np.array([math.sin(theta), math.cos(theta)])
    v = np.array([math.cos(theta), -math.sin(theta)])
    horizontal = major_m**2 * np.outer(u, u) + minor_m**2 * np.outer(v, v)
    cov = np.zeros((3, 3))
    cov[:2, :2] = horizontal
    cov[2, 2] = up_m**2
    return cov.reshape(9)


# ------------------------------------------------------------------ sources

class NmeaSource:
    """Bytes from a receiver: UDP (listen), TCP (connect) or a serial port, non-blocking."""

    def __init__(self, url: str, baud_rate: int, reconnect_period_s: float) -> None:
        parsed = urlparse(url)
        self.url = url
        self.scheme = parsed.scheme
        if self.scheme in ("udp", "tcp"):
            if not parsed.hostname or parsed.port is None:
                raise DriverConfigError(f"source {url!r}: expected {self.scheme}://HOST:PORT")
            self.address = (parsed.hostname, parsed.port)
        elif self.scheme == "serial":
            if not parsed.path:
                raise DriverConfigError(f"source {url!r}: expected serial:///dev/ttyXXX")
            self.address = (parsed.path, 0)
        else:
            raise DriverConfigError(f"source {url!r}: scheme must be udp, tcp or serial")
        self.baud_rate = baud_rate
        self.reconnect_period_s = reconnect_period_s
        self._sock: socket.socket | None = None
        self._serial: Any = None
        self._next_try_s = -math.inf
        self.connected = False

    def open(self) -> str:
        """Open (UDP bind, serial open) or start connecting (TCP); DeviceError if it cannot."""
        if self.scheme == "udp":
            sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            try:
                sock.bind(self.address)
            except OSError as exc:
                sock.close()
                raise DeviceError(f"cannot listen on {self.url}: {exc.strerror or exc}") from exc
            sock.setblocking(False)
            self._sock = sock
            self.connected = True
            return f"listening for NMEA on {self.url}"
        if self.scheme == "serial":
            import serial

            try:
                self._serial = serial.Serial(self.address[0], self.baud_rate, timeout=0)
            except (serial.SerialException, OSError, ValueError) as exc:
                raise DeviceError(f"cannot open {self.address[0]} at {self.baud_rate} baud: {exc}") from exc
            self.connected = True
            return f"reading NMEA from {self.address[0]} at {self.baud_rate} baud"
        return f"connecting to the NMEA server at {self.url}"

    def read(self, now: float) -> bytes:
        """Whatever is waiting (b"" if nothing); reconnects a TCP stream that dropped."""
        if self.scheme == "udp":
            chunks = []
            assert self._sock is not None
            while True:
                try:
                    chunks.append(self._sock.recv(65535))
                except BlockingIOError:
                    return b"".join(chunks)
                except OSError as exc:
                    raise DeviceError(f"NMEA receive on {self.url} failed: {exc}") from exc
        if self.scheme == "serial":
            import serial

            try:
                waiting = self._serial.in_waiting
                return self._serial.read(waiting) if waiting else b""
            except (serial.SerialException, OSError) as exc:
                raise DeviceError(f"NMEA read from {self.address[0]} failed: {exc}") from exc
        return self._read_tcp(now)

    def _read_tcp(self, now: float) -> bytes:
        if self._sock is None:
            if now < self._next_try_s:
                return b""
            self._next_try_s = now + self.reconnect_period_s
            sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
            sock.setblocking(False)
            err = sock.connect_ex(self.address)
            if err not in (0, 115, 114, 11):  # EINPROGRESS, EALREADY, EAGAIN
                sock.close()
                return b""
            self._sock = sock
        chunks = []
        while True:
            try:
                data = self._sock.recv(65535)
            except (BlockingIOError, InterruptedError):
                break
            except OSError:  # refused or reset: try again later
                self._drop()
                break
            if not data:  # the server closed the stream
                self._drop()
                break
            self.connected = True
            chunks.append(data)
        return b"".join(chunks)

    def _drop(self) -> None:
        if self._sock is not None:
            self._sock.close()
        self._sock = None
        self.connected = False

    def close(self) -> None:
        self._drop()
        if self._serial is not None:
            self._serial.close()
            self._serial = None


# ------------------------------------------------------------------ driver

@dataclass
class NmeaGnssParams(DriverParams):
    source: str = field(default="udp://127.0.0.1:10110", metadata={
        "help": "udp://HOST:PORT (listen), tcp://HOST:PORT (connect) or serial:///dev/ttyXXX"})
    baud_rate: int = field(default=115200, metadata={"min": 300, "max": 4000000, "unit": "bit/s"})
    rate_hz: float = field(default=10.0, metadata={"min": 0.1, "max": 100.0, "unit": "Hz",
                           "help": "the receiver's epoch rate"})
    poll_period_s: float = field(default=0.01, metadata={"min": 0.001, "max": 0.1, "unit": "s"})
    epoch_gap_s: float = field(default=0.02, metadata={"min": 0.0, "unit": "s",
                               "help": "an epoch is complete this long after its last sentence"})
    require_checksum: bool = True
    uere_m: float = field(default=1.5, metadata={"min": 0.0, "unit": "m",
                          "help": "user equivalent range error: sigma per axis = HDOP * uere_m without GST"})
    vdop_factor: float = field(default=1.7, metadata={"min": 0.0, "help": "vertical sigma / horizontal without GST"})
    min_sigma_m: float = field(default=0.01, metadata={"min": 0.0, "unit": "m",
                               "help": "floor on every reported sigma (a receiver never knows better)"})
    heading_sigma_deg: float = field(default=2.0, metadata={"min": 0.0, "unit": "deg",
                                     "help": "course-over-ground sigma reported"})
    course_min_speed_mps: float = field(default=1.0, metadata={"min": 0.0, "unit": "m/s", "help": (
        "below this speed (or without a course) the last course is held and reported with a 180 deg "
        "sigma: a receiver's course over ground means nothing at a standstill")})
    speed_sigma_knots: float = field(default=0.1, metadata={"min": 0.0, "unit": "kn"})
    stale_fix_s: float = field(default=2.0, metadata={"min": 0.1, "unit": "s",
                               "help": "no valid, advancing fix for this long: DEGRADED"})
    bad_input_window_s: float = field(default=5.0, metadata={"min": 0.1, "unit": "s",
                                      "help": "DEGRADED while bad sentences arrived within this window"})
    log_interval_s: float = field(default=5.0, metadata={"min": 0.1, "unit": "s"})
    reconnect_period_s: float = field(default=1.0, metadata={"min": 0.05, "unit": "s"})
    fix_topic: str = "gnss/fix"


class NmeaGnssDriver(Driver):
    """Position driver (capability ``position``) for an NMEA 0183 receiver."""

    Params = NmeaGnssParams
    capabilities = ("position",)

    def declared_streams(self) -> tuple[StreamSpec, ...]:
        return (StreamSpec("nmea", self.params.rate_hz),)

    def setup_device(self) -> None:
        p = self.params
        self._source = NmeaSource(p.source, p.baud_rate, p.reconnect_period_s)
        self._assembler = EpochAssembler()
        self._buffer = b""
        self._last_sentence_s = -math.inf
        self._last_valid_s: float | None = None
        self._last_utc_s: float | None = None
        self._course_deg = 0.0
        self._opened = False
        self.epochs_published = 0
        self.sentences_read = 0
        self.errors = InputErrorCounter(f"NMEA {p.source}", self.log.warn, p.log_interval_s)
        self._fix_pub = self.create_api_publisher(carma_msgs.GnssFix, p.fix_topic)
        guarded = self._guarded(lambda _m: self._poll(), f"NMEA {p.source}")
        self.create_timer(p.poll_period_s, lambda: guarded(None))

    def post_device(self) -> str:
        result = self._source.open()
        self._opened = True
        self._opened_s = self.now()
        return result

    def teardown_device(self) -> None:
        source = getattr(self, "_source", None)
        if source is not None:
            source.close()

    def _health_tick(self) -> None:
        super()._health_tick()
        if getattr(self, "_opened", False):
            self._judge(self.now())

    # -------------------------------------------------------------- reading
    def _poll(self) -> None:
        if not self._opened:
            return
        now = self.now()
        data = self._source.read(now)
        if data:
            self._feed(data, now)
        pending = self._assembler.pending
        if pending is not None and now - self._last_sentence_s >= self.params.epoch_gap_s:
            self._publish(self._assembler.flush(), now)

    def _feed(self, data: bytes, now: float) -> None:
        buffer = self._buffer + data
        *lines, rest = buffer.replace(b"\r", b"\n").split(b"\n")
        if len(rest) > _MAX_LINE_BYTES:
            self.errors.count("malformed_sentences", f"{len(rest)} bytes without a line end", now)
            rest = b""
        self._buffer = rest
        if self._source.scheme == "udp" and rest:
            # a datagram is whole: a last sentence without a line end is complete
            lines.append(rest)
            self._buffer = b""
        good = 0
        for line in lines:
            if not line.strip():
                continue
            try:
                sentence = parse_sentence(line, self.params.require_checksum)
                done = self._assembler.add(sentence)
            except NmeaError as exc:
                self.errors.count(exc.kind, str(exc), now)
                continue
            good += 1
            self.sentences_read += 1
            self._last_sentence_s = now
            if done is not None:
                self._publish(done, now)
        if good:
            self.device_data("nmea")

    # ------------------------------------------------------------ publishing
    def _publish(self, epoch: NmeaEpoch | None, now: float) -> None:
        if epoch is None or not epoch.has_position and epoch.quality is None and epoch.rmc_valid is None:
            return
        p = self.params
        advancing = epoch.utc_s is None or self._last_utc_s is None or epoch.utc_s != self._last_utc_s
        if epoch.utc_s is not None:
            self._last_utc_s = epoch.utc_s
        self.epochs_published += 1
        if not (epoch.valid and advancing):
            self._fix_pub.publish(carma_msgs.GnssFix(header=header(now, "gnss"),
                                                     status=carma_msgs.GnssFix.STATUS_NO_FIX, speed_unit="kn"))
            return
        self._last_valid_s = now
        speed_kn = max(0.0, epoch.speed_knots or 0.0)
        if epoch.course_deg is not None and speed_kn * _MPS_PER_KNOT >= p.course_min_speed_mps:
            self._course_deg = epoch.course_deg % 360.0
            heading_var = p.heading_sigma_deg**2
        else:
            heading_var = 180.0**2
        self._fix_pub.publish(carma_msgs.GnssFix(
            header=header(now, "gnss"), status=carma_msgs.GnssFix.STATUS_FIX,
            latitude_deg=float(epoch.latitude_deg), longitude_deg=float(epoch.longitude_deg),  # type: ignore[arg-type]
            altitude_m=(epoch.altitude_msl_m or 0.0) + epoch.geoid_separation_m,
            position_covariance=self._covariance(epoch),
            heading_deg=self._course_deg, heading_variance_deg2=heading_var,
            speed=speed_kn, speed_unit="kn", speed_variance=p.speed_sigma_knots**2,
        ))

    def _covariance(self, epoch: NmeaEpoch) -> np.ndarray:
        p = self.params
        floor = p.min_sigma_m
        gst = epoch.gst
        if gst is not None:
            _rms, major, minor, orient, sig_lat, sig_lon, sig_alt = gst
            up = max(sig_alt if sig_alt is not None else (major or floor) * p.vdop_factor, floor)
            if major is not None and minor is not None and orient is not None:
                return ellipse_covariance_enu(max(major, floor), max(minor, floor), orient, up)
            if sig_lat is not None and sig_lon is not None:
                return np.diag([max(sig_lon, floor) ** 2, max(sig_lat, floor) ** 2, up**2]).reshape(9)
        hdop = epoch.hdop if epoch.hdop is not None else 99.0
        h = max(hdop * p.uere_m, floor)
        v = max(p.vdop_factor * h, floor)
        return np.diag([h * h, h * h, v * v]).reshape(9)

    # --------------------------------------------------------------- health
    def _judge(self, now: float) -> None:
        p = self.params
        last_bad = self.errors.last_seen_s()
        if last_bad is not None and now - last_bad <= p.bad_input_window_s:
            self._degrade("nmea_input", f"bad NMEA input within the last {p.bad_input_window_s:g} s")
        else:
            self._degrade("nmea_input", None)
        heard = now - self._last_sentence_s <= 5.0 / p.rate_hz
        valid_age = None if self._last_valid_s is None else now - self._last_valid_s
        if heard and (valid_age is None or valid_age > p.stale_fix_s) and now - self._opened_s > p.stale_fix_s:
            self._degrade("fix", f"receiver talks but has had no valid fix for {p.stale_fix_s:g} s")
        else:
            self._degrade("fix", None)

    def _degrade(self, source: str, reason: str | None) -> None:
        """Report a degradation only when it changes (this runs every health check)."""
        reasons = self.__dict__.setdefault("_degraded_reasons", {})
        if reasons.get(source) != reason:
            reasons[source] = reason
            self.report_degraded(reason, source=source)
