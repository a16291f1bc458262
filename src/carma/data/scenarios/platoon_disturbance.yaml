# The standard platoon disturbance (docs: REFERENCE "Standard platoon disturbance"), with
# 7 CARMA vehicles behind a human-driven leader, for side-by-side comparison with SUMO.
# The simulated humans of the CARMA vehicles keep the default driver.override_ttc_s (none):
# in a string this tight (ACC time gap 0.5 s) a TTC trigger would make safety drivers tap the
# brake at every disturbance; when set, the world measures TTC to the vehicle ahead only.
# Take-over requests come only from the plug-ins, and Yield does not make them for a follower
# behind or for the leader the ACC already follows.
name: platoon_disturbance
description: Leader + 7 CARMA vehicles at 25 m/s in lane 0 of the 6 km freeway; the leader
  holds 25 m/s until 60 s, brakes at 2 m/s^2 to 20 m/s, holds 20 s, then accelerates at
  1 m/s^2 back to 25 m/s.  Ideal radio (no loss), no other traffic.
road: freeway_long
duration_s: 200.0
step_s: 0.1
radio:
  dsrc: {range_m: 300, base_loss: 0.0, distance_loss_exponent: 0.0, latency_s: 0.0, jitter_s: 0.0}
vehicles:
  - {id: leader, type: human, lane: 0, downtrack_m: 260, speed_mps: 25, driver: {desired_speed_mps: 25},
     dynamics: {actuator_lag_s: 0.0}}   # follows the scripted profile exactly
  - {id: veh1, type: carma, lane: 0, downtrack_m: 230, speed_mps: 25}
  - {id: veh2, type: carma, lane: 0, downtrack_m: 200, speed_mps: 25}
  - {id: veh3, type: carma, lane: 0, downtrack_m: 170, speed_mps: 25}
  - {id: veh4, type: carma, lane: 0, downtrack_m: 140, speed_mps: 25}
  - {id: veh5, type: carma, lane: 0, downtrack_m: 110, speed_mps: 25}
  - {id: veh6, type: carma, lane: 0, downtrack_m: 80, speed_mps: 25}
  - {id: veh7, type: carma, lane: 0, downtrack_m: 50, speed_mps: 25}
events:
  - {type: speed_disturbance, vehicle: leader, at_s: 60, target_speed_mps: 20, change_rate_mps2: 2.0,
     hold_s: 20, return_rate_mps2: 1.0, return_speed_mps: 25}
