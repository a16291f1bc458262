# A CARMA vehicle on the on-ramp merges into freeway traffic.
name: onramp_merge
description: CARMA vehicle veh1 enters on the ramp (lane 0), joins the acceleration lane at
  400 m and must merge into lane 1 before 700 m, among IDM/MOBIL mainline traffic.
road: freeway_onramp
duration_s: 70.0
step_s: 0.1
vehicles:
  - id: veh1
    type: carma
    lane: 0
    downtrack_m: 60
    speed_mps: 18
    route: freeway_onramp_lane0
    config: {}
traffic:
  initial: {vehicles_per_km: 10, speed_mps: 27, lanes: [1, 2]}
  flows:
    - {lane: 1, rate_vph: 1100, entry_speed_mps: 27}
    - {lane: 2, rate_vph: 900, entry_speed_mps: 29}
    - {lane: 0, rate_vph: 300, entry_speed_mps: 18}
