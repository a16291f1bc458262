"""Cheap bounds that let the tracker skip measurement/track pairs that cannot pass the
association gate, and the chi-square gate itself.

Every bound here is conservative: a pair it rejects would have failed the exact gate, so
skipping it changes no result, only the cost (the exact innovation and, for a track with no
pair left, its whole prediction are never built).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from carma.environment.sensor_fusion.inputs import CLASS_UNKNOWN, HostPose, RadarMount, RadarScan
from carma.environment.sensor_fusion.tracks import DEFAULT_SIZES_M, Track, TrackerConfig

__all__ = ["GATE_SLACK", "surely_outside_gate", "position_bound", "position_surely_outside_gate",
           "radar_pairs_maybe_in_gate", "radar_should_see", "chi2_quantile"]

GATE_SLACK = 1.01
"""Pairs are skipped only when the bound exceeds the gate by this factor (rounding room)."""


def surely_outside_gate(x_m: float, y_m: float, p_trace_m2: float,
                        reach: tuple[float, float, float], size_m: tuple[float, float],
                        std_m: float, gate: float) -> bool:
    """True when a radar detection cannot pass the gate of a track predicted at
    ``(x_m, y_m)`` with position-covariance trace ``p_trace_m2``, so that the exact
    measurement model and innovation need not be built.

    ``reach`` is the detection's reflecting point and the trace of its position
    covariance.  The box measurement moves the reflection to a centre at most half the
    footprint's diagonal away and adds at most ``max(std^2, extent^2 / 12)`` of variance
    per box axis, so the innovation's position block ``S`` has trace at most
    ``p_trace + r_trace + those``; its largest eigenvalue is below that trace, and the
    3-dof NIS is at least its position part, so ``NIS >= miss^2 / trace``.
    """
    rx, ry, r_trace = reach
    length, width = size_m
    miss = math.hypot(rx - x_m, ry - y_m) - 0.5 * math.hypot(length, width)
    if miss <= 0.0:
        return False
    var_bound = std_m * std_m
    s_trace = (p_trace_m2 + r_trace + max(var_bound, length * length / 12.0)
               + max(var_bound, width * width / 12.0))
    return miss * miss > GATE_SLACK * gate * s_trace


def chi2_quantile(probability: float, dof: int) -> float:
    """The chi-square gate for ``probability`` and ``dof`` degrees of freedom: exactly
    ``scipy.stats.chi2.ppf`` (which is ``scipy.special.chdtri(dof, 1 - p)``), without
    importing scipy.stats (about 0.6 s of start-up)."""
    from scipy.special import chdtri

    return float(chdtri(dof, 1.0 - probability))


def position_bound(track: Track, t: float, cfg: TrackerConfig) -> tuple[float, float, float]:
    """``(x, y, trace bound)`` of ``track`` predicted to ``t``: the position exactly as
    :func:`cv_filter.predict` computes it (``x + dt vx``: the products with the transition
    matrix's zeros and ones are exact), and an upper bound on the trace of the predicted
    position covariance (the propagated trace plus the largest process noise, padded for
    rounding), without building any matrix."""
    dt = t - track.time_s
    x0, x1, v0, v1 = track.x
    p00, _, p02, _, p11, _, p13, p22, _, p33 = track.p
    dt2 = dt * dt
    cross = 2.0 * dt * (p02 + p13)
    q_trace = 2.0 * max(cfg.accel_psd_m2ps3, cfg.lateral_accel_psd_m2ps3) * abs(dt) ** 3 / 3.0
    trace = p00 + p11 + cross + dt2 * (p22 + p33) + q_trace
    pad = 1.0e-9 * (p00 + p11 + abs(cross) + dt2 * (p22 + p33) + q_trace)
    return x0 + dt * v0, x1 + dt * v1, trace + pad


def position_surely_outside_gate(track: Track, t: float, cfg: TrackerConfig, z_x_m: float,
                                 z_y_m: float, r_trace_m2: float, gate: float) -> bool:
    """True when a position measurement ``(z_x_m, z_y_m)`` (position-covariance trace
    ``r_trace_m2``) cannot pass ``gate`` against ``track`` predicted to ``t``.

    The NIS is at least its position part (a marginal Mahalanobis distance never exceeds
    the joint one), which is at least the squared miss over the trace of the position block
    of ``S`` (its largest eigenvalue is below its trace); :func:`position_bound` bounds the
    track's part of that trace without predicting it.
    """
    x0, y0, p_bound = position_bound(track, t, cfg)
    miss2 = (z_x_m - x0) ** 2 + (z_y_m - y0) ** 2
    return miss2 > GATE_SLACK * gate * (p_bound + r_trace_m2)


def radar_should_see(x: Sequence[float], scan: RadarScan, host: HostPose, mount: RadarMount) -> bool:
    """True when the predicted position ``x`` lies inside the scan's coverage, so that
    a scan without a detection of it counts as a miss."""
    c, s = math.cos(host.yaw_rad), math.sin(host.yaw_rad)
    sensor_x = host.x_m + c * mount.x_m - s * mount.y_m
    sensor_y = host.y_m + s * mount.x_m + c * mount.y_m
    dx, dy = x[0] - sensor_x, x[1] - sensor_y
    azimuth = math.atan2(dy, dx) - host.yaw_rad - mount.yaw_rad
    azimuth = (azimuth + math.pi) % (2.0 * math.pi) - math.pi
    return scan.covers(math.hypot(dx, dy), azimuth)


def radar_pairs_maybe_in_gate(tracks: Sequence[Track], t: float, cfg: TrackerConfig,
                              reach: Sequence[tuple[float, float, float]],
                              detection_sizes_m: Sequence[tuple[float, float]],
                              gate: float) -> tuple[list[list[int]], list[tuple[float, float]]]:
    """For each track of a radar scan, the detections it may pair with -- all but those
    whose pair surely fails ``gate`` (so neither the pair's model nor, for a track with
    none left, the track's prediction need be built) -- and its predicted position.

    :func:`surely_outside_gate` for every pair with the track's footprint taken as large
    as any the pair could use -- the reported sizes in the scan (``detection_sizes_m``),
    the track's own, every class default -- and its centre-offset sigma as large as any
    of those gives: a larger footprint only lowers the bound, so a pair skipped here is
    skipped by the exact per-pair test too.  The per-track part is computed once, the
    per-pair part is a distance and a comparison.
    """
    defaults = [*cfg.default_sizes_m.values(), DEFAULT_SIZES_M[CLASS_UNKNOWN]]   # see _default_size
    scan_length = max([size[0] for size in detection_sizes_m] + [size[0] for size in defaults])
    scan_width = max([size[1] for size in detection_sizes_m] + [size[1] for size in defaults])
    scaled_gate = GATE_SLACK * gate
    known_std, fraction = cfg.known_size_offset_std_m, cfg.offset_std_fraction
    hypot = math.hypot
    candidates: list[list[int]] = []
    positions: list[tuple[float, float]] = []
    for track in tracks:
        x0, y0, bound = position_bound(track, t, cfg)
        positions.append((x0, y0))
        length, width = scan_length, scan_width
        for size in (track.v2x_size_m, track.radar_size_m):
            if size is not None:
                length, width = max(length, size[0]), max(width, size[1])
        std = max(known_std, fraction * 0.5 * max(length, width))
        var = std * std
        base = bound + max(var, length * length / 12.0) + max(var, width * width / 12.0)
        half_diagonal = 0.5 * hypot(length, width)
        pairs = []
        for j, (rx, ry, r_trace) in enumerate(reach):
            miss = hypot(rx - x0, ry - y0) - half_diagonal
            if miss <= 0.0 or not miss * miss > scaled_gate * (base + r_trace):
                pairs.append(j)
        candidates.append(pairs)
    return candidates, positions
