"""CAN radar driver: tracks from DBC messages, so adding a radar model is a configuration file.

Publishes ``carma_msgs/RadarObjectList`` on ``/<vehicle>/drivers/radar/objects`` as
``sim_radar`` does (sensor frame: x forward, y left; azimuth positive left; range rate
negative when closing).  Automotive radars (Delphi ESR, Continental ARS, Bosch MRR) send
one CAN message per track slot each scan; the configuration names those messages
(``track_messages``) and, within them, which signals are the track id, range, azimuth,
range rate, status and (optionally) width, each with its scale (e.g. ``scale: -1`` for an
azimuth counted clockwise, ``0.01745`` for degrees to radians).

A scan is published when ``scan_end_message`` arrives (default: the last track message),
with the tracks whose status is in ``valid_status`` (empty: every slot with a non-zero
range) heard since the previous scan.  A slot without an id signal gets its slot number
as the track id.  Variances are the configured sensor sigmas; the field of view and
range are the radar's data-sheet values, so sensor fusion knows what the radar could see.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from typing import Any

from carma.drivers.errors import DriverConfigError
from carma.drivers.hardware.can_bus import CanDeviceDriver, CanDeviceParams
from carma.drivers.hardware.common import DbcSignalMap, SignalRef
from carma.msgs import carma_msgs, header

__all__ = ["CanRadarParams", "CanRadarDriver"]


@dataclass
class CanRadarParams(CanDeviceParams):
    track_messages: list[str] = field(default_factory=list, metadata={
        "help": "the DBC messages holding one track each; a single entry 're:PATTERN' selects by regex"})
    tracks: dict[str, dict[str, Any]] = field(default_factory=dict, metadata={
        "help": "range_m, azimuth_rad, range_rate_mps [, track_id, status, width_m]: "
                "{signal, scale, offset} within each track message"})
    valid_status: list[float] = field(default_factory=list, metadata={
        "help": "decoded status values of a live track (empty: any slot with range > 0)"})
    scan_end_message: str = field(default="", metadata={"help": "default: the last track message"})
    range_sigma_m: float = field(default=0.25, metadata={"min": 0.0, "unit": "m"})
    azimuth_sigma_deg: float = field(default=0.3, metadata={"min": 0.0, "unit": "deg"})
    range_rate_sigma_mps: float = field(default=0.12, metadata={"min": 0.0, "unit": "m/s"})
    max_range_m: float = field(default=150.0, metadata={"min": 0.1, "unit": "m"})
    fov_deg: float = field(default=20.0, metadata={"min": 0.1, "max": 360.0, "unit": "deg"})
    near_range_m: float = field(default=60.0, metadata={"min": 0.0, "unit": "m"})
    near_fov_deg: float = field(default=90.0, metadata={"min": 0.0, "max": 360.0, "unit": "deg"})
    objects_topic: str = "radar/objects"


_TRACK_FIELDS = ("range_m", "azimuth_rad", "range_rate_mps", "track_id", "status", "width_m")
_REQUIRED = ("range_m", "azimuth_rad", "range_rate_mps")


class CanRadarDriver(CanDeviceDriver):
    """Forward radar on CAN (capability ``sensor``)."""

    Params = CanRadarParams
    capabilities = ("sensor",)

    def configure_signals(self, db: Any) -> list[tuple[Any, bool]]:
        p = self.params
        owner = f"driver {self.name}"
        names = list(p.track_messages)
        if len(names) == 1 and names[0].startswith("re:"):
            pattern = re.compile(names[0][3:])
            names = sorted(m.name for m in db.messages if pattern.fullmatch(m.name))
            if not names:
                raise DriverConfigError(f"{owner}: key 'track_messages': no DBC message matches {pattern.pattern!r}")
        if not names:
            raise DriverConfigError(f"{owner}: key 'track_messages': name the DBC messages that hold the tracks")
        unknown = [k for k in p.tracks if k not in _TRACK_FIELDS]
        if unknown:
            raise DriverConfigError(f"{owner}: key 'tracks.{unknown[0]}': unknown (known: {', '.join(_TRACK_FIELDS)})")
        missing = [k for k in _REQUIRED if k not in p.tracks]
        if missing:
            raise DriverConfigError(f"{owner}: key 'tracks.{missing[0]}': required")
        self._slots: dict[str, int] = {}
        self._refs: dict[str, dict[str, SignalRef]] = {}
        messages = []
        for slot, name in enumerate(names, start=1):
            refs = {}
            for key, spec in p.tracks.items():
                if not isinstance(spec, dict) or "signal" not in spec:
                    raise DriverConfigError(f"{owner}: key 'tracks.{key}': expected {{signal, scale, offset}}")
                try:
                    refs[key] = SignalRef(message=name, **spec)
                except (TypeError, ValueError) as exc:
                    raise DriverConfigError(f"{owner}: key 'tracks.{key}': {exc}") from None
            checked = DbcSignalMap(db, refs, owner, f"tracks (in {name})")
            self._refs[name] = checked.refs
            self._slots[name] = slot
            messages.append(checked.messages[name])
        end = p.scan_end_message or names[-1]
        try:
            end_message = db.get_message_by_name(end)
        except KeyError:
            raise DriverConfigError(f"{owner}: key 'scan_end_message': no message {end!r} in the DBC") from None
        self._scan_end = end
        self._valid = set(p.valid_status)
        self._scan: dict[int, Any] = {}
        used: list[tuple[Any, bool]] = [(m, m.name == names[0]) for m in messages]
        if end not in self._slots:
            used.append((end_message, True))
        return used

    def setup_device(self) -> None:
        super().setup_device()
        p = self.params
        self._variances = (p.range_sigma_m**2, math.radians(p.azimuth_sigma_deg) ** 2, p.range_rate_sigma_mps**2)
        self._pub = self.create_api_publisher(carma_msgs.RadarObjectList, p.objects_topic)
        self.scans_published = 0

    def on_frame(self, message: Any, decoded: dict[str, Any], now: float) -> None:
        refs = self._refs.get(message.name)
        if refs is not None:
            self._track(message.name, refs, decoded)
        if message.name == self._scan_end:
            self._publish(now)

    def _track(self, name: str, refs: dict[str, SignalRef], decoded: dict[str, Any]) -> None:
        status = refs.get("status")
        range_m = refs["range_m"].value(decoded)
        if status is not None and self._valid:
            if status.value(decoded) not in self._valid:
                return
        elif range_m <= 0.0:
            return
        if not (math.isfinite(range_m) and range_m > 0.0):
            return
        track_id = int(refs["track_id"].value(decoded)) if "track_id" in refs else self._slots[name]
        width = refs["width_m"].value(decoded) if "width_m" in refs else 0.0
        self._scan[self._slots[name]] = (track_id, range_m, refs["azimuth_rad"].value(decoded),
                                         refs["range_rate_mps"].value(decoded), max(0.0, width))

    def _publish(self, now: float) -> None:
        p = self.params
        rv, av, rrv = self._variances
        tracks = sorted(self._scan.values(), key=lambda t: t[1])
        self._scan = {}
        self.scans_published += 1
        self._pub.publish(carma_msgs.RadarObjectList(
            header=header(now, "radar"),
            objects=[carma_msgs.RadarObject(
                id=track_id & 0xFFFFFFFF, range_m=r, azimuth_rad=az, range_rate_mps=rr, range_variance=rv,
                azimuth_variance=av, range_rate_variance=rrv, length_m=0.0, width_m=w, object_class=0,
            ) for track_id, r, az, rr, w in tracks],
            max_range_m=p.max_range_m, fov_rad=math.radians(p.fov_deg),
            near_range_m=p.near_range_m if p.near_fov_deg > 0.0 else 0.0,
            near_fov_rad=math.radians(p.near_fov_deg) if p.near_range_m > 0.0 else 0.0,
        ))
