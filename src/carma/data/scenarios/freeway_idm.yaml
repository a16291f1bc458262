# One CARMA vehicle in IDM/MOBIL traffic on the straight three-lane freeway.
name: freeway_idm
description: One CARMA vehicle (veh1, middle lane) behind a human-driven lead car that slows
  from 25 to 18 m/s at 40 s, in IDM/MOBIL traffic fed by entry flows on every lane.
road: freeway_straight
duration_s: 100.0
step_s: 0.1
world:
  collision_policy: stop
  world_state_rate_hz: 10
radio:
  dsrc: {range_m: 300, base_loss: 0.02, distance_loss_exponent: 6, latency_s: 0.002, jitter_s: 0.001}
  cellular: {setup_delay_s: 3.0, latency_s: 0.06, jitter_s: 0.02}
vehicles:
  - id: veh1
    type: carma
    lane: 1
    downtrack_m: 300
    speed_mps: 25
    route: freeway_straight
    config: {}
  - id: lead
    type: human
    lane: 1
    downtrack_m: 360
    speed_mps: 25
    driver: {desired_speed_mps: 25}
traffic:
  idm: {time_headway_s: 1.5, max_accel_mps2: 1.0, comfortable_decel_mps2: 1.67, min_gap_m: 2.0}
  mobil: {politeness: 0.25, safe_decel_mps2: 4.0, threshold_mps2: 0.2}
  initial: {vehicles_per_km: 6, speed_mps: 25}
  flows:
    - {lane: 0, rate_vph: 600, entry_speed_mps: 24}
    - {lane: 1, rate_vph: 600, entry_speed_mps: 26}
    - {lane: 2, rate_vph: 600, entry_speed_mps: 28}
events:
  - {type: speed_disturbance, vehicle: lead, at_s: 40, target_speed_mps: 18, change_rate_mps2: 2.0,
     hold_s: 20, return_rate_mps2: 1.0, return_speed_mps: 25}
