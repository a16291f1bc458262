# A CARMA vehicle approaches a fixed-time signalized intersection with an RSU.
name: signal_approach
description: CARMA vehicle veh1 on the arterial approach (40 mph) to the signal at 600 m
  (30 s green, 4 s yellow, 2 s all red, 20 s cross green, 4 s yellow, 2 s all red); an RSU
  at the intersection; light traffic in both lanes.
road: arterial_signal
duration_s: 45.0
step_s: 0.1
infrastructure:
  - {id: rsu1, downtrack_m: 600, offset_m: 10}
vehicles:
  - id: veh1
    type: carma
    lane: 0
    downtrack_m: 100
    speed_mps: 15
    route: arterial_signal
    config: {}
traffic:
  mobil: {politeness: 0.3}
  flows:
    - {lane: 0, rate_vph: 400, entry_speed_mps: 15}
    - {lane: 1, rate_vph: 400, entry_speed_mps: 15}
