# Benchmark: about 100 non-connected IDM/MOBIL vehicles on the three-lane freeway.
name: bench_traffic_100
description: About 100 non-connected vehicles (initial fill 11.5 veh/km/lane on 3 km x 3
  lanes, entry flows that keep the count steady); no CARMA vehicle.
road: freeway_straight
duration_s: 300.0
step_s: 0.1
traffic:
  initial: {vehicles_per_km: 11.5, speed_mps: 26}
  flows:
    - {lane: 0, rate_vph: 1000, entry_speed_mps: 25}
    - {lane: 1, rate_vph: 1050, entry_speed_mps: 27}
    - {lane: 2, rate_vph: 1100, entry_speed_mps: 29}
