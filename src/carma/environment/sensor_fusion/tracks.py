"""Track records of the object tracker: its parameters, counters, snapshots and the
filter state of one track.

:class:`Track` is the tracker's working state of one object (a constant-velocity Kalman
filter in the map frame plus the bookkeeping for confirmation, coasting and BSM
binding); :class:`TrackedObject` is the immutable snapshot the tracker hands out.
The rules that say when a track is stale (:func:`is_stale`, :func:`stale_deadline_s`) are
pure functions of a track and the configuration; the association, merging and the
lifecycle's bookkeeping are :mod:`.tracker`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from carma.environment.geometry.geodesy import enu_yaw_rad_to_heading_deg
from carma.environment.sensor_fusion import cv_filter
from carma.environment.sensor_fusion.errors import FusionConfigError
from carma.environment.sensor_fusion.inputs import (
    CLASS_CYCLIST,
    CLASS_PEDESTRIAN,
    CLASS_STATIC,
    CLASS_UNKNOWN,
    CLASS_VEHICLE,
)

__all__ = [
    "SOURCE_RADAR",
    "SOURCE_V2X",
    "DEFAULT_SIZES_M",
    "default_size_m",
    "TrackerConfig",
    "TrackerStats",
    "TrackedObject",
    "Track",
    "snapshot",
    "snapshots",
    "is_stale",
    "stale_deadline_s",
    "misses_explained",
]

SOURCE_RADAR = 1   # equal to carma_msgs/ExternalObject.SOURCE_RADAR
SOURCE_V2X = 2     # equal to carma_msgs/ExternalObject.SOURCE_V2X

DEFAULT_SIZES_M: dict[int, tuple[float, float]] = {   # class -> (length, width), m
    CLASS_UNKNOWN: (4.5, 1.8),      # a forward radar on a road mostly sees cars
    CLASS_VEHICLE: (4.5, 1.8),
    CLASS_PEDESTRIAN: (0.5, 0.5),
    CLASS_CYCLIST: (1.8, 0.6),
    CLASS_STATIC: (0.5, 0.5),
}


def _positive(name: str, value: float) -> None:
    if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0.0):
        raise FusionConfigError(f"TrackerConfig.{name}: must be a number > 0, got {value!r}")


@dataclass(frozen=True, slots=True)
class TrackerConfig:
    """Tracker parameters (SI).  Invalid values raise :class:`FusionConfigError`."""

    accel_psd_m2ps3: float = 3.0             # white-acceleration spectral density along the track
    lateral_accel_psd_m2ps3: float = 3.0     # ... across it (see the module docstring)
    gate_probability: float = 0.999          # chi-square gate for association
    confirm_hits: int = 3                    # M of M-of-N confirmation
    confirm_window: int = 5                  # N of M-of-N confirmation
    tentative_timeout_s: float = 0.5         # a tentative track silent this long is deleted
    delete_after_s: float = 1.5              # a confirmed track silent this long is deleted ...
    coast_miss_probability: float = 1.0e-6   # ... unless its misses are this likely at its hit rate
    max_coast_s: float = 4.0                 # ... and never later than this
    v2x_binding_timeout_s: float = 1.0       # a BSM binding is live this long after its last BSM
    source_recent_s: float = 0.5             # a source counts in ``sources`` this long
    v2x_accel_hold_s: float = 0.5            # a BSM's acceleration drives predictions this long (0: never)
    max_lateness_s: float = 0.5              # measurements older than a track by more are dropped
    init_tangential_speed_std_mps: float = 3.0   # radar birth: speed across the line of sight
    init_speed_std_mps: float = 10.0         # V2X birth without speed/heading
    radar_range_reference: str = "nearest_face"  # or "center": what radar range_m measures to
    offset_std_fraction: float = 0.25        # centre-offset sigma when the size is a class default
    known_size_offset_std_m: float = 0.2     # centre-offset sigma when the size is reported
    min_heading_speed_mps: float = 1.0       # below this, heading is not taken from velocity
    confidence_reference_m: float = 1.0      # position sigma at which confidence is 0.5
    default_sizes_m: dict[int, tuple[float, float]] = field(
        default_factory=lambda: dict(DEFAULT_SIZES_M))

    def __post_init__(self) -> None:
        if not 0.0 < self.coast_miss_probability < 1.0:
            raise FusionConfigError("TrackerConfig.coast_miss_probability: must be in (0, 1), "
                                    f"got {self.coast_miss_probability!r}")
        if not (isinstance(self.max_coast_s, (int, float)) and self.max_coast_s >= self.delete_after_s):
            raise FusionConfigError(f"TrackerConfig.max_coast_s ({self.max_coast_s!r}) must be >= "
                                    f"delete_after_s ({self.delete_after_s!r})")
        for name in ("accel_psd_m2ps3", "lateral_accel_psd_m2ps3", "tentative_timeout_s", "delete_after_s",
                     "v2x_binding_timeout_s", "source_recent_s", "max_lateness_s",
                     "init_tangential_speed_std_mps", "init_speed_std_mps",
                     "offset_std_fraction", "known_size_offset_std_m", "min_heading_speed_mps",
                     "confidence_reference_m"):
            _positive(name, getattr(self, name))
        if not (isinstance(self.v2x_accel_hold_s, (int, float)) and math.isfinite(self.v2x_accel_hold_s)
                and self.v2x_accel_hold_s >= 0.0):
            raise FusionConfigError("TrackerConfig.v2x_accel_hold_s: must be a number >= 0 (0: "
                                    f"BSM accelerations unused), got {self.v2x_accel_hold_s!r}")
        if not 0.0 < self.gate_probability < 1.0:
            raise FusionConfigError(
                f"TrackerConfig.gate_probability: must be in (0, 1), got {self.gate_probability}")
        for name in ("confirm_hits", "confirm_window"):
            value = getattr(self, name)
            if not isinstance(value, int) or isinstance(value, bool) or value < 1:
                raise FusionConfigError(f"TrackerConfig.{name}: must be an integer >= 1, got {value!r}")
        if self.confirm_hits > self.confirm_window:
            raise FusionConfigError(
                f"TrackerConfig.confirm_hits ({self.confirm_hits}) exceeds confirm_window "
                f"({self.confirm_window})")
        if self.radar_range_reference not in ("nearest_face", "center"):
            raise FusionConfigError(
                "TrackerConfig.radar_range_reference: must be 'nearest_face' or 'center', "
                f"got {self.radar_range_reference!r}")
        for cls, size in self.default_sizes_m.items():
            if len(size) != 2 or min(size) <= 0.0:
                raise FusionConfigError(f"TrackerConfig.default_sizes_m[{cls}]: need (length, width) > 0")


@dataclass(slots=True)
class TrackerStats:
    """Counters for diagnostics and benchmarks."""

    radar_scans: int = 0
    radar_detections: int = 0
    radar_associations: int = 0
    v2x_reports: int = 0
    v2x_gate_bindings: int = 0
    v2x_resets: int = 0
    late_dropped: int = 0
    births: int = 0
    confirmations: int = 0
    deletions: int = 0
    merges: int = 0


@dataclass(slots=True)
class TrackedObject:
    """A snapshot of one track, predicted to ``stamp_s`` (map frame, SI).

    ``covariance`` is the 4x4 state covariance (``[x, y, vx, vy]``); ``confidence`` maps
    the position uncertainty to 0..1 (0.5 when the position sigma equals
    ``TrackerConfig.confidence_reference_m``).  ``sources`` is a bit set of
    :data:`SOURCE_RADAR` and :data:`SOURCE_V2X` that updated it recently.

    Each call of :meth:`.MultiObjectTracker.objects` makes new records (not frozen: a
    frozen dataclass costs several microseconds more to build, per object and tick);
    treat them as read-only.  ``covariance`` is a read-only array.
    """

    id: int
    stamp_s: float
    bsm_id: str
    sources: int
    object_class: int
    x_m: float
    y_m: float
    vx_mps: float
    vy_mps: float
    covariance: np.ndarray
    length_m: float
    width_m: float
    heading_deg: float
    speed_mps: float
    confidence: float
    last_update_s: float
    confirmed: bool


@dataclass(slots=True)
class Track:
    """One track's working state: its filter (``x``, ``p`` at ``time_s``), the counts that
    decide confirmation and coasting, its sources and its BSM binding.

    ``x`` is the state tuple ``(x_m, y_m, vx_mps, vy_mps)`` and ``p`` its covariance
    packed as in :mod:`.cv_filter` (the ten entries of the upper triangle).
    """

    id: int
    x: cv_filter.State
    p: cv_filter.Packed
    time_s: float
    last_update_s: float
    object_class: int
    confirmed: bool = False
    hits: int = 1
    chances: int = 1
    radar_hits: int = 0              # scans that detected it (after its birth)
    radar_chances: int = 0           # scans that should have detected it
    radar_misses_since_hit: int = 0  # consecutive scans that should have, and did not
    last_radar_s: float | None = None
    last_v2x_s: float | None = None
    bsm_id: str | None = None
    radar_size_m: tuple[float, float] | None = None
    v2x_size_m: tuple[float, float] | None = None
    heading_yaw_rad: float | None = None
    # the newest BSM's longitudinal acceleration (m/s^2, along the track's heading), its
    # BSM time, and the time after which predictions no longer apply it
    accel_mps2: float = 0.0
    accel_stamp_s: float = -math.inf
    accel_until_s: float = -math.inf
    # the last prediction: (t_s, x, p, time_s, heading_yaw_rad, cfg, accel, (x_pred, p_pred))
    _prediction: tuple | None = field(default=None, repr=False, compare=False)

    def predicted(self, t_s: float, cfg: TrackerConfig) -> tuple[cv_filter.State, cv_filter.Packed]:
        """State at ``t_s``: process noise along the track's heading (from its velocity, or
        its last known heading) at ``accel_psd_m2ps3`` and across it at
        ``lateral_accel_psd_m2ps3``; with no heading known (never moved), ``accel_psd_m2ps3`` on both.

        The last result is kept and returned again while the inputs are the same objects
        and values -- a radar scan, a BSM and the published snapshot often ask for the
        same track at the same time.  ``x`` and ``p`` are immutable tuples, replaced on
        each update, so their identity names the filter state.
        """
        cached = self._prediction
        accel = (self.accel_mps2, self.accel_until_s)
        if (cached is not None and cached[0] == t_s and cached[1] is self.x and cached[2] is self.p
                and cached[3] == self.time_s and cached[4] == self.heading_yaw_rad
                and cached[5] is cfg and cached[6] == accel):
            return cached[7]
        x = self.x
        if math.hypot(x[2], x[3]) >= cfg.min_heading_speed_mps:
            yaw: float | None = math.atan2(x[3], x[2])
        else:
            yaw = self.heading_yaw_rad
        dt = t_s - self.time_s
        if yaw is None:
            result = cv_filter.predict(x, self.p, dt, cfg.accel_psd_m2ps3)
        else:
            # The BSM's acceleration acts from the track's time until it expires (forward),
            # or over the whole retrodiction when it is live at the track's time.
            a, until = self.accel_mps2, self.accel_until_s
            if a == 0.0 or self.time_s > until:
                a, on = 0.0, 0.0
            else:
                on = min(dt, until - self.time_s) if dt > 0.0 else -dt
            result = cv_filter.predict(x, self.p, dt, cfg.accel_psd_m2ps3,
                                       cfg.lateral_accel_psd_m2ps3, yaw, a, on)
        self._prediction = (t_s, x, self.p, self.time_s, self.heading_yaw_rad, cfg, accel, result)
        return result


def state_at(track: Track, now_s: float, cfg: TrackerConfig) -> tuple[cv_filter.State, cv_filter.Packed]:
    """The filter state of ``track`` for a snapshot at ``now_s``: predicted when ``now_s``
    is after the track's time, else as it is."""
    if now_s > track.time_s:
        return track.predicted(now_s, cfg)
    return track.x, track.p


def default_size_m(cfg: TrackerConfig, *classes: int) -> tuple[float, float]:
    """The ``(length, width)`` [m] assumed for an object of the first known class in
    ``classes`` whose size nobody reported (``cfg.default_sizes_m``, else the unknown class's)."""
    for cls in classes:
        if cls != CLASS_UNKNOWN and cls in cfg.default_sizes_m:
            return cfg.default_sizes_m[cls]
    return cfg.default_sizes_m.get(CLASS_UNKNOWN, DEFAULT_SIZES_M[CLASS_UNKNOWN])


def snapshots(tracks: list[Track], now_s: float, cfg: TrackerConfig) -> list[TrackedObject]:
    """:func:`snapshot` of each track, their covariances made by one array construction
    (read-only views of one ``(n, 4, 4)`` array)."""
    states = [state_at(track, now_s, cfg) for track in tracks]
    if not states:
        return []
    covariances = np.array([cv_filter.rows(p) for _, p in states])
    covariances.setflags(write=False)
    return [snapshot(track, now_s, cfg, state, cov)
            for track, state, cov in zip(tracks, states, covariances)]


def snapshot(track: Track, now_s: float, cfg: TrackerConfig,
             state: tuple[cv_filter.State, cv_filter.Packed] | None = None,
             covariance: np.ndarray | None = None) -> TrackedObject:
    """The :class:`TrackedObject` of ``track`` at ``now_s`` (see :func:`state_at`);
    ``state`` and ``covariance`` (the 4x4 matrix of its ``p``), when given, are that state."""
    x, p = state if state is not None else state_at(track, now_s, cfg)
    vx, vy = x[2], x[3]
    speed = math.hypot(vx, vy)
    if speed >= cfg.min_heading_speed_mps:
        yaw = math.atan2(vy, vx)
    elif track.heading_yaw_rad is not None:
        yaw = track.heading_yaw_rad
    else:
        yaw = math.pi / 2.0   # unknown: report north
    sources = 0
    if track.last_radar_s is not None and now_s - track.last_radar_s <= cfg.source_recent_s:
        sources |= SOURCE_RADAR
    if track.last_v2x_s is not None and now_s - track.last_v2x_s <= cfg.source_recent_s:
        sources |= SOURCE_V2X
    # no reported size: the class default the tracker placed the centre with (half a default
    # length behind a radar's nearest face), so that consumers' bumper-to-bumper gaps end at
    # that face -- reporting 0 here put every unsized radar-only object 2.25 m farther away
    size = track.v2x_size_m or track.radar_size_m or default_size_m(cfg, track.object_class)
    position_var = 0.5 * (p[0] + p[4])
    ref2 = cfg.confidence_reference_m ** 2
    if covariance is None:
        covariance = cv_filter.unpack(p)
        covariance.setflags(write=False)     # shared with the published message: read-only
    return TrackedObject(
        id=track.id, stamp_s=float(now_s), bsm_id=track.bsm_id or "", sources=sources,
        object_class=track.object_class, x_m=float(x[0]), y_m=float(x[1]),
        vx_mps=float(vx), vy_mps=float(vy), covariance=covariance,
        length_m=float(size[0]), width_m=float(size[1]),
        heading_deg=enu_yaw_rad_to_heading_deg(yaw), speed_mps=float(speed),
        confidence=float(ref2 / (ref2 + position_var)), last_update_s=track.last_update_s,
        confirmed=track.confirmed,
    )


# ----------------------------------------------------------------- staleness rules
def is_stale(track: Track, now_s: float, cfg: TrackerConfig) -> bool:
    """True when ``track`` has gone without updates too long at ``now_s``: a tentative one
    after ``tentative_timeout_s``; a confirmed one after ``max_coast_s``, or after
    ``delete_after_s`` unless the radar's own record explains the silence
    (:func:`misses_explained`)."""
    silent_s = now_s - track.last_update_s
    if not track.confirmed:
        return silent_s > cfg.tentative_timeout_s
    if silent_s > cfg.max_coast_s:
        return True
    return silent_s > cfg.delete_after_s and not misses_explained(track, cfg)


def stale_deadline_s(track: Track, cfg: TrackerConfig) -> float:
    """A time before which ``track`` cannot be stale, with a margin for the rounding of
    ``now - last_update`` against the timeout."""
    timeout = cfg.delete_after_s if track.confirmed else cfg.tentative_timeout_s
    return track.last_update_s + timeout - 1.0e-6 * (1.0 + abs(track.last_update_s))


def misses_explained(track: Track, cfg: TrackerConfig) -> bool:
    """True while the radar missing ``track`` this often in a row is still likely
    (above ``coast_miss_probability``) at its own hit rate before this run of misses
    (Laplace estimate), so an object that was seen every scan and then vanished is
    not kept because of its own silence."""
    misses = track.radar_misses_since_hit
    if misses == 0:
        return False          # silent without a scan that should have seen it
    hit_rate = (track.radar_hits + 1) / (track.radar_chances - misses + 2)
    return (1.0 - hit_rate) ** misses >= cfg.coast_miss_probability
