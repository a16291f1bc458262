# Issue 6 acceptance: cruising through speed-limit changes; guidance disengages at route end.
name: cruise
description: One CARMA vehicle cruises the 3 km speed-zone freeway (65, 50, 60, 40 mph) with light
  IDM traffic in the other lane; guidance engages at 2 s and disengages when the route completes.
road: freeway_speed_zones
duration_s: 138.0
step_s: 0.1
vehicles:
  - id: veh1
    type: carma
    lane: 0
    downtrack_m: 20
    speed_mps: 20
    route: freeway_speed_zones
    config:
      operator: {engage_at_s: 2.0}
traffic:
  initial: {vehicles_per_km: 4, speed_mps: 25, lanes: [1]}
  flows:
    - {lane: 1, rate_vph: 400, entry_speed_mps: 25}
