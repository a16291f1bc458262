"""SpeedHarmonizationMetrics from hand-made world states: local and pooled variance, travel time."""

from __future__ import annotations

import numpy as np
import pytest

from carma.msgs import carma_msgs, header
from carma.report.speed_harmonization import SpeedHarmonizationMetrics, SpeedHarmonizationWindow


def _state(t: float, vehicles: list[tuple[str, float, float, int]]):
    return carma_msgs.SimWorldState(
        header=header(t), vehicles=[carma_msgs.SimVehicleTruth(vehicle_id=v, speed_mps=sp, lane_index=int(s) % 2)
                                    for v, s, sp, _ in vehicles],
        kinds=[k for *_, k in vehicles], downtrack_m=np.array([s for _, s, _, _ in vehicles], dtype=float))


def test_local_variance_compares_vehicles_in_the_same_cell_only():
    m = SpeedHarmonizationMetrics(SpeedHarmonizationWindow(bottleneck_m=1000.0, upstream_m=200.0, cell_m=100.0,
                                                           warmup_s=0.0, travel_from_m=0.0, travel_to_m=50.0))
    # cell [800, 900): 20 and 22 m/s; cell [900, 1000): 10 and 10; one outside the window
    m.on_world_state(_state(0.0, [("a", 810.0, 20.0, 2), ("b", 851.0, 22.0, 0), ("c", 910.0, 10.0, 0),
                                  ("d", 990.0, 10.0, 0), ("e", 1200.0, 30.0, 0)]))
    m.on_world_state(_state(0.5, [("a", 820.0, 99.0, 2)]))  # between samples: not sampled
    out = m.finish()
    assert out["local_speed_variance_m2ps2"] == pytest.approx(((20 - 21) ** 2 + (22 - 21) ** 2) / 2)
    # per lane (lane = downtrack parity here): only c (910 m, lane 0) and d (990 m, lane 0) share one
    assert out["lane_speed_variance_m2ps2"] == 0.0
    assert out["pooled_speed_variance_m2ps2"] == pytest.approx(float(np.var([20, 22, 10, 10], ddof=1)), abs=1e-4)
    assert out["speed_samples"] == 4 and out["mean_speed_mps"] == pytest.approx(15.5)


def test_travel_time_interpolates_the_crossings():
    m = SpeedHarmonizationMetrics(SpeedHarmonizationWindow(travel_from_m=100.0, travel_to_m=300.0, warmup_s=0.0))
    for k in range(0, 40):
        t = float(k)
        m.on_world_state(_state(t, [("car", 10.0 * t, 10.0, 2), ("human", 5.0 + 20.0 * t, 20.0, 0)]))
    out = m.finish()
    assert out["travel_time_carma_s"] == pytest.approx(20.0)
    assert out["travel_time_human_s"] == pytest.approx(10.0)
    assert out["travel_vehicles"] == 2 and out["travel_time_s"] == pytest.approx(15.0)
