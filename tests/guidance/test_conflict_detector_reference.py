"""The vectorised conflict search gives exactly what the original cell-by-cell search gave.

``_reference_search`` is the detector's search as it was written first: every neighbour
point's margin box hashed into a dict of grid cells, then one cell lookup per host point
with a Python comparison per candidate.  The vectorised search replaced it for speed (it
was a large share of a 20-vehicle run); these tests hold it to the same conflict spaces,
field for field and bit for bit, on random traffic built to hit the edge cases: points
exactly at the margins, several stored paths of one vehicle, equal time differences,
host points in the past.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from carma.guidance.conflict_detector import (
    BEHIND_TOLERANCE_M,
    ConflictDetector,
    ConflictDetectorConfig,
    ConflictSpace,
    RoutePath,
)

_EPS = 1e-9


def _reference_search(cfg: ConflictDetectorConfig, host: RoutePath,
                      paths: list[tuple[str, RoutePath]], now: float) -> list[ConflictSpace]:
    """The original grid search (dict of cells, candidates in insertion order)."""
    cd, cc, ct = cfg.cell_downtrack_m, cfg.cell_crosstrack_m, cfg.cell_time_s
    md, mc, mt = cfg.margin_downtrack_m + _EPS, cfg.margin_crosstrack_m + _EPS, cfg.margin_time_s + _EPS
    cells: dict[tuple[int, int, int], list[tuple[int, int]]] = {}
    for key, (_, path) in enumerate(paths):
        for i in range(len(path)):
            d, c, t = path.downtrack_m[i], path.crosstrack_m[i], path.time_s[i]
            for a in range(math.floor((d - md) / cd), math.floor((d + md) / cd) + 1):
                for b in range(math.floor((c - mc) / cc), math.floor((c + mc) / cc) + 1):
                    for k in range(math.floor((t - mt) / ct), math.floor((t + mt) / ct) + 1):
                        cells.setdefault((a, b, k), []).append((key, i))
    spaces: list[ConflictSpace] = []
    run: list[tuple[int, dict[str, tuple[float, float, float]]]] = []

    def close_run() -> None:
        if not run:
            return
        first, last = run[0][0], run[-1][0]
        met: dict[str, tuple[float, float, float]] = {}
        for _, hit in run:
            for vid, seen in hit.items():
                met.setdefault(vid, seen)
        behind = tuple(sorted(v for v, (_, rel, _) in met.items() if rel < -BEHIND_TOLERANCE_M))
        relevant = {v: m for v, m in met.items() if v not in behind} or met
        spaces.append(ConflictSpace(
            start_downtrack_m=float(host.downtrack_m[first]), end_downtrack_m=float(host.downtrack_m[last]),
            start_time_s=float(host.time_s[first]), end_time_s=float(host.time_s[last]),
            crosstrack_m=float(host.crosstrack_m[first]), vehicle_ids=tuple(sorted(met)),
            other_speed_mps=min(speed for speed, _, _ in relevant.values()), behind_vehicle_ids=behind,
            other_downtrack_m=min(d for _, _, d in relevant.values())))
        run.clear()

    for i in range(len(host)):
        t = float(host.time_s[i])
        if t < now:
            continue
        d, c = float(host.downtrack_m[i]), float(host.crosstrack_m[i])
        hit: dict[str, tuple[float, float, float]] = {}
        closest: dict[str, float] = {}
        for key, j in cells.get((math.floor(d / cd), math.floor(c / cc), math.floor(t / ct)), []):
            vid, other = paths[key]
            dt = abs(other.time_s[j] - t)
            if (abs(other.downtrack_m[j] - d) <= md and abs(other.crosstrack_m[j] - c) <= mc and dt <= mt
                    and dt < closest.get(vid, math.inf)):
                closest[vid] = dt
                od = float(other.downtrack_m[j])
                hit[vid] = (other.speed_at(j), od - d, od)
        if hit:
            run.append((i, hit))
        else:
            close_run()
    close_run()
    return spaces


def _lane_path(rng: np.random.Generator, t0: float, n: int) -> RoutePath:
    """A vehicle on a 0.1 s grid in one of three lanes, speed varying, sometimes stopped."""
    t = t0 + 0.1 * np.arange(n)
    speed = max(0.0, rng.normal(22.0, 6.0)) * (rng.random() > 0.1)
    accel = rng.normal(0.0, 1.0)
    d = rng.uniform(0.0, 60.0) + np.maximum(0.0, speed * (t - t0) + 0.5 * accel * (t - t0) ** 2)
    lane = float(rng.integers(-1, 2)) * 3.7
    c = lane + rng.normal(0.0, 0.4) + np.linspace(0.0, rng.choice([0.0, 3.7, -3.7]), n) * (rng.random() < 0.3)
    # snap some points to round numbers so margins are hit exactly
    snap = rng.random(n) < 0.2
    d[snap] = np.round(d[snap])
    return RoutePath(t, d, c)


def _random_case(rng: np.random.Generator) -> tuple[RoutePath, list[tuple[str, RoutePath]], float]:
    host_t0 = float(np.round(rng.uniform(0.0, 2.0), 1))
    host = _lane_path(rng, host_t0, int(rng.integers(1, 400)))
    paths = []
    for k in range(int(rng.integers(1, 12))):
        vid = f"v{int(rng.integers(0, 6))}"  # repeats: a broadcast path and requested paths of one vehicle
        t0 = float(np.round(rng.uniform(0.0, 3.0), 1)) + (0.05 if rng.random() < 0.2 else 0.0)
        paths.append((vid, _lane_path(rng, t0, int(rng.integers(1, 61)))))
    now = float(rng.choice([0.0, host_t0, host_t0 + 0.3, float(rng.uniform(0.0, 4.0))]))
    return host, paths, now


@pytest.mark.parametrize("seed", range(40))
def test_vectorised_search_equals_the_grid_search(seed: int) -> None:
    rng = np.random.default_rng(seed)
    configs = [ConflictDetectorConfig(),
               ConflictDetectorConfig(cell_downtrack_m=3.0, cell_crosstrack_m=1.0, cell_time_s=0.05,
                                      margin_downtrack_m=4.0, margin_crosstrack_m=2.0, margin_time_s=0.3)]
    compared = found = 0
    for _ in range(10):
        host, paths, now = _random_case(rng)
        for cfg in configs:
            det = ConflictDetector(cfg)
            det.set_host_path(host, now=-math.inf)
            for k, (vid, path) in enumerate(paths):
                det.add_requested_path(f"p{k}", vid, path, now=-math.inf, expires_s=math.inf)
            got = det.conflicts(now)
            assert got == _reference_search(cfg, host, paths, now)
            compared += 1
            found += len(got)
    assert compared == 20 and found > 0  # the cases do produce conflicts


def test_equal_time_differences_take_the_first_point_and_the_first_path() -> None:
    # Host stopped at 100 m; two points of one neighbour 0.1 s either side of a host point,
    # at different downtracks: the earlier point wins, then the earlier stored path.
    cfg = ConflictDetectorConfig()
    host = RoutePath([1.0], [100.0], [0.0])
    a = RoutePath([0.9, 1.1], [98.0, 103.0], [0.0, 0.0])
    b = RoutePath([0.9], [97.0], [0.0])
    for order in ([("v", a), ("v", b)], [("v", b), ("v", a)]):
        det = ConflictDetector(cfg)
        det.set_host_path(host, now=0.0)
        for k, (vid, path) in enumerate(order):
            det.add_requested_path(f"p{k}", vid, path, now=0.0)
        got = det.conflicts(0.0)
        assert got == _reference_search(cfg, host, order, 0.0)
        assert got[0].other_downtrack_m == order[0][1].downtrack_m[0]
