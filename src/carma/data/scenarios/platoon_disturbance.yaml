# The standard platoon disturbance (REFERENCE "Standard platoon disturbance") run by a platoon
# of 8 CARMA vehicles with the Platooning plug-in, so the peak spacing errors per follower
# compare with SUMO's controllers (bench/bench_platoon.py prints them side by side).
# The leader is a CARMA vehicle too: its operator holds a 25 m/s speed limit (the road allows
# 29 m/s, so followers can close up), and the scripted disturbance reaches it the same way,
# through the operator (docs/USER_GUIDE.md, "a speed disturbance on a CARMA vehicle").  The
# vehicles start 22 m apart, about the platoon's gap (0.6 s + 2 m), which their safety drivers
# keep until guidance engages; they form one platoon by joining at the rear once engaged and
# settle before the steady-state window 40-60 s.
# Default radio (DSRC: 2 ms latency, 1 ms jitter, loss growing with distance).
# Variants: --set '*.guidance.plugin_params.Platooning.time_gap_s=...', radio loss with
# bench/bench_platoon.py --loss, the actuator lag with --lag-s, 12 vehicles with --vehicles 12.
name: platoon_disturbance
description: 8 CARMA vehicles with the Platooning plug-in at 25 m/s in lane 0 of the 6 km freeway;
  they form one platoon, then the leader holds 25 m/s until 60 s, brakes at 2 m/s^2 to 20 m/s,
  holds 20 s, then accelerates at 1 m/s^2 back to 25 m/s (the reference's standard disturbance).
road: freeway_long
duration_s: 200.0
step_s: 0.1
vehicles:
  # the safety drivers keep a platoon-like 0.6 s headway until guidance engages (about 4 s)
  - {id: veh0, type: carma, lane: 0, downtrack_m: 300.0, speed_mps: 25, driver: &close {idm: {time_headway_s: 0.6}},
     config: {operator: {engage_at_s: 1.0, plugins_on: [Platooning], speed_limits: [{at_s: 0.0, speed_mps: 25.0}]}}}
  - {id: veh1, type: carma, lane: 0, downtrack_m: 278.0, speed_mps: 25, driver: *close, config: &platooning
       {operator: {engage_at_s: 1.0, plugins_on: [Platooning]}}}
  - {id: veh2, type: carma, lane: 0, downtrack_m: 256.0, speed_mps: 25, driver: *close, config: *platooning}
  - {id: veh3, type: carma, lane: 0, downtrack_m: 234.0, speed_mps: 25, driver: *close, config: *platooning}
  - {id: veh4, type: carma, lane: 0, downtrack_m: 212.0, speed_mps: 25, driver: *close, config: *platooning}
  - {id: veh5, type: carma, lane: 0, downtrack_m: 190.0, speed_mps: 25, driver: *close, config: *platooning}
  - {id: veh6, type: carma, lane: 0, downtrack_m: 168.0, speed_mps: 25, driver: *close, config: *platooning}
  - {id: veh7, type: carma, lane: 0, downtrack_m: 146.0, speed_mps: 25, driver: *close, config: *platooning}
events:
  - {type: speed_disturbance, vehicle: veh0, at_s: 60, target_speed_mps: 20, change_rate_mps2: 2.0,
     hold_s: 20, return_rate_mps2: 1.0, return_speed_mps: 25}
