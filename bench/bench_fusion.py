"""Sensor fusion benchmark: accuracy, identity and cost on a synthetic multi-lane road.

A host drives east at 25 m/s in the middle of three lanes among ``--vehicles`` others; each
lane has its own constant speed (22, 27, 30 m/s), so vehicles overtake each other and the
host on both sides but never overlap; every second vehicle is connected, sending BSMs at
10 Hz; a forward radar (150 m, 40 deg, 10 Hz) sees those in
view.  Reports position RMSE against truth, mean NEES (2 dof; consistent ~ 2), identity
switches (a truth vehicle's nearest track id changing), and the wall time per radar frame
and per BSM.  Deterministic for a given --seed (wall times aside).

    PYTHONPATH=src .venv/bin/python bench/bench_fusion.py --vehicles 12 --duration 30
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np

from carma.environment.geometry.geodesy import GeoPoint, LocalFrame
from carma.environment.sensor_fusion import testing as synth
from carma.environment.sensor_fusion.measurement import V2xNoise, v2x_observation
from carma.environment.sensor_fusion.tracker import MultiObjectTracker


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--vehicles", type=int, default=12)
    parser.add_argument("--duration", type=float, default=30.0)
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--detection-probability", type=float, default=0.95)
    args = parser.parse_args()

    rng = np.random.default_rng(args.seed)
    frame = LocalFrame(GeoPoint(38.9548, -77.1498, 100.0))
    host_speed = 25.0
    lane_speed_mps = (22.0, 27.0, 30.0)   # right, host's, left: overtakes on both sides
    targets = []
    for i in range(args.vehicles):
        lane_y = 3.7 * (i % 3 - 1)
        targets.append(synth.TruthTarget(
            f"v{i}", x0_m=15.0 + 12.0 * i + rng.uniform(-3, 3), y0_m=lane_y,
            vx_mps=lane_speed_mps[i % 3], vy_mps=0.0,
            bsm_id=f"{0x10000000 + i:08x}" if i % 2 == 0 else None))
    import scipy.optimize  # noqa: F401  -- imported on the tracker's first scan: not part of its cost

    tracker = MultiObjectTracker()
    radar_wall = bsm_wall = 0.0
    n_bsm = 0
    sq_err: list[float] = []
    nees: list[float] = []
    last_id: dict[str, int] = {}
    switches = 0
    steps = int(args.duration / 0.1)
    for k in range(steps):
        t = 0.1 * k
        host = synth.host_pose(t, speed_mps=host_speed)
        scan = synth.radar_scan(t, targets, host, rng,
                                detection_probability=args.detection_probability)
        start = time.perf_counter()
        tracker.update_radar(scan, host)
        radar_wall += time.perf_counter() - start
        for target in targets:
            if target.bsm_id is None:
                continue
            obs = v2x_observation(synth.bsm(t + 0.05, target, frame, rng), frame, V2xNoise())
            start = time.perf_counter()
            tracker.update_v2x(obs)
            bsm_wall += time.perf_counter() - start
            n_bsm += 1
        if t < 2.0:
            continue
        objects = tracker.objects(t + 0.05)
        for target in targets:
            pos = target.position(t + 0.05)
            rel = pos - np.array([host.x_m, host.y_m])
            visible = target.bsm_id is not None or (np.hypot(*rel) < 140.0
                                                    and abs(math.atan2(rel[1], rel[0])) < 0.3)
            if not visible or not objects:
                continue
            best = min(objects, key=lambda o: math.hypot(o.x_m - pos[0], o.y_m - pos[1]))
            err = np.array([best.x_m, best.y_m]) - pos
            if float(err @ err) > 25.0:
                continue
            sq_err.append(float(err @ err))
            nees.append(float(err @ np.linalg.solve(best.covariance[:2, :2], err)))
            if target.name in last_id and last_id[target.name] != best.id:
                switches += 1
            last_id[target.name] = best.id
    print(f"vehicles={args.vehicles} duration_s={args.duration} seed={args.seed} "
          f"pd={args.detection_probability}")
    print(f"position_rmse_m={math.sqrt(np.mean(sq_err)):.3f} mean_nees_2dof={np.mean(nees):.2f} "
          f"id_switches={switches} tracks_born={tracker.stats.births} "
          f"merges={tracker.stats.merges}")
    print(f"radar_frame_ms={1e3 * radar_wall / steps:.3f} bsm_update_ms={1e3 * bsm_wall / max(n_bsm, 1):.3f} "
          f"detections_per_frame={tracker.stats.radar_detections / steps:.1f}")


if __name__ == "__main__":
    main()
