# speed-harmonization-lane-drop without the server and the plug-in (the baseline): the same
# road, vehicles, traffic and seeds.  Keep it in step with speed-harmonization-lane-drop.yaml.
name: speed-harmonization-lane-drop-baseline
description: Baseline of speed-harmonization-lane-drop without the server and the plug-in; eight CARMA
  vehicles cruise towards a lane drop at 2400 m in dense IDM/MOBIL traffic.
road: freeway_lane_drop
duration_s: 150.0
step_s: 0.1
radio:
  cellular: {setup_delay_s: 3.0, latency_s: 0.06, jitter_s: 0.02, loss: 0.0}
infrastructure:
  - id: sh_server
    downtrack_m: 2400.0
    offset_m: 25.0
vehicles:
  - {id: veh0, type: carma, lane: 1, downtrack_m: 1150.0, speed_mps: 22, route: speed_harmonization_lane_drop,
     config: &sh {operator: {engage_at_s: 1.0}}}
  - {id: veh1, type: carma, lane: 1, downtrack_m: 1000.0, speed_mps: 22, route: speed_harmonization_lane_drop, config: *sh}
  - {id: veh2, type: carma, lane: 1, downtrack_m: 850.0, speed_mps: 22, route: speed_harmonization_lane_drop, config: *sh}
  - {id: veh3, type: carma, lane: 1, downtrack_m: 700.0, speed_mps: 25, route: speed_harmonization_lane_drop, config: *sh}
  - {id: veh4, type: carma, lane: 1, downtrack_m: 550.0, speed_mps: 25, route: speed_harmonization_lane_drop, config: *sh}
  - {id: veh5, type: carma, lane: 1, downtrack_m: 400.0, speed_mps: 25, route: speed_harmonization_lane_drop, config: *sh}
  - {id: veh6, type: carma, lane: 1, downtrack_m: 250.0, speed_mps: 25, route: speed_harmonization_lane_drop, config: *sh}
  - {id: veh7, type: carma, lane: 1, downtrack_m: 100.0, speed_mps: 25, route: speed_harmonization_lane_drop, config: *sh}
traffic:
  idm: {time_headway_s: 1.5, max_accel_mps2: 1.0, comfortable_decel_mps2: 1.67, min_gap_m: 2.0}
  mobil: {politeness: 0.25, safe_decel_mps2: 4.0, threshold_mps2: 0.2}
  initial: {vehicles_per_km: 12, speed_mps: 24, lanes: [0, 1], desired_speed_factor_std: 0.1}
  flows:
    - {lane: 0, rate_vph: 1000, entry_speed_mps: 25, desired_speed_factor_std: 0.1}
    - {lane: 1, rate_vph: 900, entry_speed_mps: 27, desired_speed_factor_std: 0.1}
