"""Multi-object tracking of neighbours from radar detections and BSMs.

Each track is a constant-velocity Kalman filter in the map frame (state
``[x, y, vx, vy]``), its process noise split along and across its heading
(``accel_psd_m2ps3``, ``lateral_accel_psd_m2ps3``).  A higher lateral value follows a lane
change sooner (12 instead of 3 flags a 0.5 s cut-in about 0.3 s earlier), but a radar-only
leader, whose lateral position the nearest-point radar measures only to within its width,
then drifts sideways while coasting through missed detections; the default keeps both equal.
A BSM's longitudinal acceleration (``accelSet.long``) is a known input of the track's
predictions along its heading for ``v2x_accel_hold_s`` after that BSM: the objects are
read 0.1-0.2 s after their last measurement (sensor latency, publish order), and without
it a leader braking at 2 m/s^2 is reported 0.3-0.6 m/s too fast (and its deceleration
too low, to the forward-collision guard).  Radar-only tracks have no such input and still
lag by acceleration x age.  Radar scans are associated to tracks by global nearest neighbour:
Mahalanobis gating (chi-square at ``gate_probability``), then the assignment that
minimises the summed negative log-likelihood (``scipy.optimize.linear_sum_assignment``).
A BSM binds its temporary id to a track: later BSMs with that id update that track
directly, so the track keeps its static id when the radar loses the vehicle.  A BSM id
not yet bound takes the best gated track that has no live binding, else starts a track.

Tracks are born tentative and confirmed after ``confirm_hits`` hits among their first
``confirm_window`` chances (a radar scan that should have seen the track, or a BSM); a
tentative track failing that, or silent for ``tentative_timeout_s``, is deleted.  A
confirmed track coasts through missed detections: it is deleted after ``delete_after_s``
without updates unless the radar's own record on it explains the silence -- each track
counts the scans that should have seen it and the hits, and while a real object detected
at that rate would still have been missed that many times in a row with a probability
above ``coast_miss_probability``, it is kept (a radar with detection probability 0.3
misses a leader for a second now and then; at 0.95 the first rule decides), never longer
than ``max_coast_s``.  Static ids count up from 1 and
are never reused.  Inputs are put in a canonical order before association and births, so
ids do not depend on the order detections arrive in.
"""

from __future__ import annotations

import math

import numpy as np

from carma.environment.geometry.geodesy import heading_deg_to_enu_yaw_rad
from carma.environment.sensor_fusion import cv_filter, kalman
from carma.environment.sensor_fusion.gating import (
    chi2_quantile,
    position_surely_outside_gate,
    radar_pairs_maybe_in_gate,
    radar_should_see,
    surely_outside_gate,
)
from carma.environment.sensor_fusion.inputs import (
    CLASS_UNKNOWN,
    CLASS_VEHICLE,
    HostPose,
    RadarDetection,
    RadarMount,
    RadarScan,
)
from carma.environment.sensor_fusion.measurement import (
    RadarGeometry,
    RadarModel,
    V2xObservation,
    FootprintOffset,
    box_radar_model,
    footprint_offset,
    radar_geometry,
    radar_model,
)
from carma.environment.sensor_fusion.tracks import (
    default_size_m,
    SOURCE_RADAR,
    SOURCE_V2X,
    Track,
    TrackedObject,
    TrackerConfig,
    TrackerStats,
    is_stale,
    snapshots,
    stale_deadline_s,
)

__all__ = [
    "SOURCE_RADAR",
    "SOURCE_V2X",
    "TrackerConfig",
    "TrackerStats",
    "TrackedObject",
    "MultiObjectTracker",
]


_INFEASIBLE = 1.0e9

def _canonical_key(geom: RadarGeometry) -> tuple[float, ...]:
    d = geom.detection
    return (round(d.range_m, 9), round(d.azimuth_rad, 12), round(d.range_rate_mps, 9),
            d.length_m, d.width_m, float(d.object_class), float(d.device_id))


class MultiObjectTracker:
    """Fuses radar scans and V2X observations into tracks with static ids.

    Call :meth:`update_radar` for each radar frame (with the host pose at the frame's
    time), :meth:`update_v2x` for each BSM, and :meth:`objects` to read the tracks.
    Time comes only from the measurements' stamps and the ``now_s`` passed in.
    """

    def __init__(self, config: TrackerConfig | None = None) -> None:
        self.config = config if config is not None else TrackerConfig()
        self.stats = TrackerStats()
        self._tracks: dict[int, Track] = {}
        self._bindings: dict[str, int] = {}
        self._next_id = 1
        self._no_stale_before_s = math.inf     # see prune()
        self._bindings_live_until_s = -math.inf  # see _bindings_live_bound_s()
        self._gate = {dof: chi2_quantile(self.config.gate_probability, dof) for dof in (2, 3, 4)}

    # ----------------------------------------------------------------- queries
    @property
    def track_ids(self) -> list[int]:
        """Ids of all live tracks (tentative and confirmed), ascending."""
        return sorted(self._tracks)

    def track_for_bsm(self, bsm_id: str) -> int | None:
        """The static id of the track a BSM temporary id is bound to, if any."""
        return self._bindings.get(bsm_id.lower())

    def gate_threshold(self, dof: int) -> float:
        """Squared Mahalanobis distance beyond which a measurement of ``dof`` is gated out."""
        return self._gate[dof]

    def objects(self, now_s: float, *, include_tentative: bool = False) -> list[TrackedObject]:
        """Delete stale tracks, then return tracks predicted to ``now_s``, sorted by id."""
        self.prune(now_s)
        tracks = self._tracks
        return snapshots([tracks[tid] for tid in sorted(tracks)
                          if include_tentative or tracks[tid].confirmed], now_s, self.config)

    # ----------------------------------------------------------------- radar
    def update_radar(self, scan: RadarScan, host: HostPose, mount: RadarMount | None = None,
                     *, validated: bool = False) -> None:
        """Associate one radar frame; ``host`` is the host pose at ``scan.stamp_s``
        (``validated``: the caller already ran ``scan.validate()``)."""
        if not validated:
            scan.validate()
        mount = mount if mount is not None else RadarMount()
        t = float(scan.stamp_s)
        cfg = self.config
        self.prune(t)
        self.stats.radar_scans += 1
        self.stats.radar_detections += len(scan.detections)

        geoms = sorted((radar_geometry(d, host, mount) for d in scan.detections), key=_canonical_key)
        tracks = []
        for tid in sorted(self._tracks):
            track = self._tracks[tid]
            if track.time_s - t > cfg.max_lateness_s:
                self.stats.late_dropped += 1
                continue
            tracks.append(track)

        gate = self._gate[3]
        cost = np.full((len(tracks), len(geoms)), _INFEASIBLE)
        candidates: dict[tuple[int, int], tuple] = {}
        # per track: the predicted position (exactly the filter's: F x is exact in
        # scalars) and the full prediction, made only for tracks with a pair to gate
        positions: list[tuple[float, float]] = []
        predictions: list[tuple[cv_filter.State, cv_filter.Packed] | None] = []
        boxes = cfg.radar_range_reference != "center"
        # per detection: the reflection and the trace of its position covariance, for the
        # cheap lower bound that skips pairs far outside the gate
        reach = [(*geom.reflection_xy, geom.position_covariance[0][0] + geom.position_covariance[1][1])
                 for geom in geoms]
        if boxes:
            maybe, positions = radar_pairs_maybe_in_gate(
                tracks, t, cfg, reach, [(g.detection.length_m, g.detection.width_m) for g in geoms
                                        if g.detection.length_m > 0.0 and g.detection.width_m > 0.0], gate)
        else:
            maybe = [list(range(len(geoms)))] * len(tracks)
        for i, track in enumerate(tracks):
            pairs = maybe[i]
            if boxes:
                if not pairs:
                    predictions.append(None)     # nothing to gate: no prediction needed
                    continue
                sizes = {j: self._radar_size(track, geoms[j].detection) for j in pairs}
            xp, pp = track.predicted(t, cfg)
            predictions.append((xp, pp))
            x0, y0 = xp[0], xp[1]
            if not boxes:
                positions.append((x0, y0))
            p_trace = pp[0] + pp[4]
            for j in pairs:
                geom = geoms[j]
                if boxes:
                    size, std = sizes[j]
                    if surely_outside_gate(x0, y0, p_trace, reach[j], size, std, gate):
                        continue
                z, r = self._radar_model(track, geom, xp, host.yaw_rad)
                u0, u1 = geom.los_unit
                innov = cv_filter.radar_innovation(xp, pp, z, u0, u1, r)
                if innov.nis <= gate:
                    cost[i, j] = innov.nis + innov.log_det_s
                    candidates[(i, j)] = innov

        assigned_tracks: set[int] = set()
        assigned_dets: set[int] = set()
        if tracks and geoms:
            from scipy.optimize import linear_sum_assignment  # on first use: scipy.optimize costs ~0.3 s to import

            rows, cols = linear_sum_assignment(cost)
            for i, j in zip(rows.tolist(), cols.tolist()):
                if (i, j) not in candidates:
                    continue
                innov = candidates[(i, j)]
                track = tracks[i]
                prediction = predictions[i]
                assert prediction is not None       # a candidate pair was predicted
                xp, pp = prediction
                track.x, track.p = cv_filter.update(xp, pp, innov)
                track.time_s = t
                det = geoms[j].detection
                if det.length_m > 0.0 and det.width_m > 0.0:
                    track.radar_size_m = (det.length_m, det.width_m)
                if det.object_class != CLASS_UNKNOWN and track.v2x_size_m is None:
                    track.object_class = det.object_class
                track.last_radar_s = t if track.last_radar_s is None else max(track.last_radar_s, t)
                track.radar_hits += 1
                track.radar_chances += 1
                track.radar_misses_since_hit = 0
                self._record_hit(track, t)
                assigned_tracks.add(i)
                assigned_dets.add(j)
                self.stats.radar_associations += 1

        for i, track in enumerate(tracks):
            if i in assigned_tracks:
                continue
            if radar_should_see(positions[i], scan, host, mount):
                track.radar_chances += 1
                track.radar_misses_since_hit += 1
                if not track.confirmed:
                    self._record_miss(track)

        for j, geom in enumerate(geoms):
            if j not in assigned_dets:
                self._birth_from_radar(geom, t, host)
        self._merge_duplicates(t, None)

    def _radar_model(self, track: Track, geom: RadarGeometry, xp: cv_filter.State,
                     host_yaw_rad: float) -> RadarModel:
        """``(z, R)`` of ``geom`` as a measurement of this track's centre."""
        cfg = self.config
        if cfg.radar_range_reference == "center":
            return radar_model(geom, FootprintOffset(0.0, 0.0), 0.0)
        size, std = self._radar_size(track, geom.detection)
        speed = math.hypot(xp[2], xp[3])
        if speed >= cfg.min_heading_speed_mps:
            yaw = math.atan2(xp[3], xp[2])
        elif track.heading_yaw_rad is not None:
            yaw = track.heading_yaw_rad
        else:
            yaw = host_yaw_rad
        sx, sy = geom.sensor_xy
        return box_radar_model(geom, sx - xp[0], sy - xp[1], yaw, size[0], size[1], std)

    def _radar_size(self, track: Track, det: RadarDetection) -> tuple[tuple[float, float], float]:
        """The footprint ``(length, width)`` assumed for ``det`` as a return from ``track``
        (reported, else the track's, else a class default) and the sigma of the centre
        offset that goes with it."""
        cfg = self.config
        if det.length_m > 0.0 and det.width_m > 0.0:
            size, known = (det.length_m, det.width_m), True
        elif track.v2x_size_m is not None:
            size, known = track.v2x_size_m, True
        elif track.radar_size_m is not None:
            size, known = track.radar_size_m, True
        else:
            size, known = self._default_size(track.object_class, det.object_class), False
        std = cfg.known_size_offset_std_m if known else cfg.offset_std_fraction * 0.5 * max(size)
        return size, std

    def _default_size(self, *classes: int) -> tuple[float, float]:
        return default_size_m(self.config, *classes)

    def _birth_from_radar(self, geom: RadarGeometry, t: float, host: HostPose) -> None:
        cfg = self.config
        det = geom.detection
        los = geom.los_unit
        if cfg.radar_range_reference == "center":
            footprint, offset_std = FootprintOffset(0.0, 0.0), 0.0
        else:
            # Assume it is aligned with the host (a lead, following or oncoming vehicle).
            known = det.length_m > 0.0 and det.width_m > 0.0
            size = (det.length_m, det.width_m) if known else self._default_size(det.object_class)
            footprint = footprint_offset(los, host.yaw_rad, size[0], size[1])
            offset_std = cfg.known_size_offset_std_m if known else \
                cfg.offset_std_fraction * footprint.offset_m
        z, r = radar_model(geom, footprint, offset_std)
        u0, u1 = los
        c, s = math.cos(host.yaw_rad), math.sin(host.yaw_rad)
        cos_angle = c * u0 + s * u1
        if abs(cos_angle) > 0.5:
            # Assume it moves parallel to the host (a lead, following or oncoming vehicle).
            speed = geom.los_speed_mps / cos_angle
            vx, vy = speed * c, speed * s
        else:
            vx, vy = geom.los_speed_mps * u0, geom.los_speed_mps * u1
        # velocity covariance: the line-of-sight speed's variance along u, the assumed
        # tangential speed's across it (n = (-u1, u0))
        var_u, var_n = geom.los_speed_variance, cfg.init_tangential_speed_std_mps ** 2
        (r00, r01, _), (_, r11, _), _ = r
        x = (z[0], z[1], vx, vy)
        p = (r00, r01, 0.0, 0.0, r11, 0.0, 0.0,
             var_u * (u0 * u0) + var_n * (u1 * u1), (var_u - var_n) * (u0 * u1),
             var_u * (u1 * u1) + var_n * (u0 * u0))
        track = self._new_track(x, p, t, det.object_class, hits=1)
        # the footprint above assumed it aligned with the host: so does its reported heading
        # until it moves (a stopped radar-only object reported facing north turned its length
        # across the road: its gap came out (length - width) / 2 too long, 1.45 m for a car)
        track.heading_yaw_rad = host.yaw_rad
        if det.length_m > 0.0 and det.width_m > 0.0:
            track.radar_size_m = (det.length_m, det.width_m)
        track.last_radar_s = t

    # ----------------------------------------------------------------- V2X
    def update_v2x(self, obs: V2xObservation) -> None:
        """Fuse one BSM (already converted into the map frame)."""
        cfg = self.config
        t = float(obs.stamp_s)
        bsm_id = obs.bsm_id.lower()
        self.prune(t)
        self.stats.v2x_reports += 1
        z, r = obs.measurement()       # H = [I 0]: the direct forms below
        dof = len(z)
        gate = self._gate[dof]

        track = self._tracks.get(self._bindings.get(bsm_id, -1))
        if track is not None:
            if track.time_s - t > cfg.max_lateness_s:
                self.stats.late_dropped += 1
                return
            xp, pp = track.predicted(t, cfg)
            innov = cv_filter.direct_innovation(xp, pp, z, r)
            if innov.nis > gate:
                # The id names the vehicle: trust the report over a state that drifted away.
                track.x, track.p = self._state_from_v2x(obs)
                self.stats.v2x_resets += 1
            else:
                track.x, track.p = cv_filter.update(xp, pp, innov)
            track.time_s = t
            self._apply_v2x(track, obs, t)
            self._merge_duplicates(t, track.id)
            return

        best: tuple[float, int] | None = None
        best_update = None
        zx, zy = z[0], z[1]
        r_trace = r[0][0] + r[1][1]
        for tid in sorted(self._tracks):
            candidate = self._tracks[tid]
            if candidate.bsm_id is not None and self._binding_live(candidate, t):
                continue
            if candidate.time_s - t > cfg.max_lateness_s:
                continue
            if position_surely_outside_gate(candidate, t, cfg, zx, zy, r_trace, gate):
                continue           # far away: not even predicted
            xp, pp = candidate.predicted(t, cfg)
            innov = cv_filter.direct_innovation(xp, pp, z, r)
            if innov.nis > gate:
                continue
            cost = innov.nis + innov.log_det_s
            if best is None or (cost, tid) < best:
                best = (cost, tid)
                best_update = (xp, pp, innov)
        if best is not None and best_update is not None:
            track = self._tracks[best[1]]
            xp, pp, innov = best_update
            track.x, track.p = cv_filter.update(xp, pp, innov)
            track.time_s = t
            if track.bsm_id is not None:
                self._bindings.pop(track.bsm_id, None)
            self.stats.v2x_gate_bindings += 1
        else:
            x, p = self._state_from_v2x(obs)
            track = self._new_track(x, p, t, CLASS_VEHICLE, hits=0)  # _apply_v2x counts the hit
        track.bsm_id = bsm_id
        self._bindings[bsm_id] = track.id
        self._bindings_live_until_s = -math.inf      # a new binding: recompute the bound
        self._apply_v2x(track, obs, t)
        self._merge_duplicates(t, track.id)

    def _bindings_live_bound_s(self) -> float:
        """A time before which every track bound now stays live (its last BSM plus the
        binding timeout, less a margin for rounding).  Later BSMs only move a bound track's
        last BSM time later, so the bound holds until a binding is made or moved (which
        resets it, see :meth:`update_v2x` and :meth:`_merge`)."""
        timeout = self.config.v2x_binding_timeout_s
        until = math.inf
        for track in self._tracks.values():
            if track.bsm_id is not None:
                if track.last_v2x_s is None:
                    return -math.inf
                until = min(until, track.last_v2x_s + timeout - 1.0e-6 * (1.0 + abs(track.last_v2x_s)))
        return until

    def _binding_live(self, track: Track, t: float) -> bool:
        return (track.last_v2x_s is not None
                and t - track.last_v2x_s <= self.config.v2x_binding_timeout_s)

    def _state_from_v2x(self, obs: V2xObservation) -> tuple[cv_filter.State, cv_filter.Packed]:
        (a00, a01), (a10, a11) = obs.position_covariance
        if obs.velocity_xy is not None and obs.velocity_covariance is not None:
            vx, vy = obs.velocity_xy
            (b00, b01), (b10, b11) = obs.velocity_covariance
        else:
            vx = vy = 0.0
            b00 = b11 = self.config.init_speed_std_mps ** 2
            b01 = b10 = 0.0
        x, y = obs.position_xy
        return (x, y, vx, vy), (a00, 0.5 * (a01 + a10), 0.0, 0.0, a11, 0.0, 0.0,
                                b00, 0.5 * (b01 + b10), b11)

    def _apply_v2x(self, track: Track, obs: V2xObservation, t: float) -> None:
        track.last_v2x_s = t if track.last_v2x_s is None else max(track.last_v2x_s, t)
        track.object_class = obs.object_class
        if obs.length_m > 0.0 and obs.width_m > 0.0:
            track.v2x_size_m = (obs.length_m, obs.width_m)
        if obs.heading_deg is not None:
            track.heading_yaw_rad = heading_deg_to_enu_yaw_rad(obs.heading_deg)
        hold = self.config.v2x_accel_hold_s
        if obs.accel_mps2 is not None and hold > 0.0 and t >= track.accel_stamp_s:
            # the newest report's acceleration drives the predictions until it is stale
            track.accel_mps2, track.accel_stamp_s, track.accel_until_s = float(obs.accel_mps2), t, t + hold
        self._record_hit(track, t)

    # ----------------------------------------------------------------- duplicates
    def _merge_duplicates(self, t: float, only_id: int | None) -> None:
        """Merge tracks that are statistically the same object at ``t``.

        Only tracks that were both bound to BSM ids, one of them no longer live, are
        candidates: that is a vehicle whose temporary id changed while the radar kept
        its old track alive.  They merge when the squared Mahalanobis distance between
        their states (position and velocity, covariance ``P1 + P2``) is inside the 4-dof
        gate; the older track (lower id) survives and takes the live binding.  Tracks seen
        in one radar frame are distinct objects and never merge; nor do two live BSM ids.
        With ``only_id`` only pairs involving that track are checked.
        """
        cfg = self.config
        tracks = self._tracks
        lateness = cfg.max_lateness_s
        # Candidates first, predictions only for them: usually every bound track is live
        # and nothing needs predicting.
        if only_id is not None:
            # one track against the others (after each BSM): one pass, no sorting
            me = tracks.get(only_id)
            if me is None or me.bsm_id is None or me.time_s - t > lateness:
                return
            if self._binding_live(me, t):
                if t < self._bindings_live_until_s:
                    return          # every bound track is live: nothing to merge with
                timeout = cfg.v2x_binding_timeout_s     # _binding_live, inlined
                others = [tid for tid, other in tracks.items()
                          if other.bsm_id is not None and other.time_s - t <= lateness
                          and (other.last_v2x_s is None or t - other.last_v2x_s > timeout)]
                if not others:
                    self._bindings_live_until_s = self._bindings_live_bound_s()
            else:
                others = [tid for tid, other in tracks.items()
                          if other.bsm_id is not None and other.time_s - t <= lateness]
            others.sort()
            pairs = [(min(only_id, o), max(only_id, o)) for o in others if o != only_id]
        else:
            bound = [tid for tid in sorted(tracks) if tracks[tid].time_s - t <= lateness
                     and tracks[tid].bsm_id is not None]
            live = {tid: self._binding_live(tracks[tid], t) for tid in bound}
            pairs = [(a, b) for i, a in enumerate(bound) for b in bound[i + 1:]
                     if not (live[a] and live[b])]
        if not pairs:
            return
        states = {tid: tracks[tid].predicted(t, cfg) for tid in sorted({i for ab in pairs for i in ab})}
        diff = np.array([[u - v for u, v in zip(states[a][0], states[b][0])] for a, b in pairs])
        cov = np.array([cv_filter.rows(tuple(u + v for u, v in zip(states[a][1], states[b][1])))
                        for a, b in pairs])
        d2 = np.einsum("ni,ni->n", diff, np.linalg.solve(cov, diff[:, :, None])[:, :, 0])
        gate = self._gate[4]
        merged: set[int] = set()
        for (a, b), dist in sorted(zip(pairs, d2.tolist()), key=lambda item: (item[1], item[0])):
            if dist > gate or a in merged or b in merged:
                continue
            self._merge(self._tracks[a], self._tracks[b], states[a], states[b], t)
            merged.add(b)

    def _merge(self, keep: Track, drop: Track, keep_state: tuple[cv_filter.State, cv_filter.Packed],
               drop_state: tuple[cv_filter.State, cv_filter.Packed], t: float) -> None:
        # rare (a temporary id change): the matrix form
        x, p = kalman.update(np.array(keep_state[0]), cv_filter.unpack(keep_state[1]),
                             np.array(drop_state[0]), np.eye(4), cv_filter.unpack(drop_state[1]))
        keep.x, keep.p, keep.time_s = tuple(x.tolist()), cv_filter.pack(p), t
        if drop.bsm_id is not None and (keep.bsm_id is None or not self._binding_live(keep, t)):
            if keep.bsm_id is not None and self._bindings.get(keep.bsm_id) == keep.id:
                del self._bindings[keep.bsm_id]
            keep.bsm_id = drop.bsm_id
            self._bindings[drop.bsm_id] = keep.id
            drop.bsm_id = None
        self._bindings_live_until_s = -math.inf      # a binding moved: recompute the bound
        keep.last_radar_s = max((v for v in (keep.last_radar_s, drop.last_radar_s) if v is not None),
                                default=None)
        keep.last_v2x_s = max((v for v in (keep.last_v2x_s, drop.last_v2x_s) if v is not None),
                              default=None)
        keep.last_update_s = max(keep.last_update_s, drop.last_update_s)
        if drop.accel_stamp_s > keep.accel_stamp_s:
            keep.accel_mps2, keep.accel_stamp_s, keep.accel_until_s = (
                drop.accel_mps2, drop.accel_stamp_s, drop.accel_until_s)
        keep.v2x_size_m = keep.v2x_size_m or drop.v2x_size_m
        keep.radar_size_m = keep.radar_size_m or drop.radar_size_m
        if keep.object_class == CLASS_UNKNOWN:
            keep.object_class = drop.object_class
        if not keep.confirmed and drop.confirmed:
            keep.confirmed = True
        keep.hits = max(keep.hits, drop.hits)
        self.stats.merges += 1
        self._delete(drop.id)

    # ----------------------------------------------------------------- lifecycle
    def _new_track(self, x: cv_filter.State, p: cv_filter.Packed, t: float, object_class: int,
                   hits: int) -> Track:
        track = Track(id=self._next_id, x=x, p=p, time_s=t, last_update_s=t,
                       object_class=object_class, hits=hits, chances=hits)
        self._next_id += 1
        self._tracks[track.id] = track
        self._no_stale_before_s = min(self._no_stale_before_s, stale_deadline_s(track, self.config))
        self.stats.births += 1
        if hits:
            self._check_confirmation(track)
        return track

    def _record_hit(self, track: Track, t: float) -> None:
        track.last_update_s = max(track.last_update_s, t)
        speed = math.hypot(track.x[2], track.x[3])
        if speed >= self.config.min_heading_speed_mps:
            track.heading_yaw_rad = math.atan2(track.x[3], track.x[2])
        if not track.confirmed:
            track.hits += 1
            track.chances += 1
            self._check_confirmation(track)

    def _record_miss(self, track: Track) -> None:
        track.chances += 1
        self._check_confirmation(track)

    def _check_confirmation(self, track: Track) -> None:
        cfg = self.config
        if track.confirmed:
            return
        if track.hits >= cfg.confirm_hits:
            track.confirmed = True
            self.stats.confirmations += 1
        elif track.chances >= cfg.confirm_window:
            self._delete(track.id)

    def prune(self, now_s: float) -> list[int]:
        """Delete tracks without updates for too long at ``now_s``; return their ids.

        Skipped (returning no ids) while ``now_s`` is safely before the earliest time any
        track can become stale; that bound is recomputed by each full pass and lowered by
        each birth (updates only move tracks' deadlines later, a confirmation too).
        """
        if now_s < self._no_stale_before_s:
            return []
        cfg = self.config
        stale = [tid for tid, track in self._tracks.items() if is_stale(track, now_s, cfg)]
        for tid in stale:
            self._delete(tid)
        self._no_stale_before_s = min((stale_deadline_s(track, cfg) for track in self._tracks.values()),
                                      default=math.inf)
        return stale

    def _delete(self, tid: int) -> None:
        track = self._tracks.pop(tid, None)
        if track is None:
            return
        if track.bsm_id is not None and self._bindings.get(track.bsm_id) == tid:
            del self._bindings[track.bsm_id]
        self.stats.deletions += 1
