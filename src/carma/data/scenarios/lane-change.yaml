# Issue 6 acceptance: the route requires a lane change with a connected vehicle in the target
# lane.  veh1 (lane 0) must reach lane 1; veh2, connected and slower (23 m/s), drives in lane 1
# just ahead of it.  veh1 broadcasts a Carma/LaneChange request with its path; veh2's plan
# conflicts and it answers NACK, which delays the change until veh1 has pulled ahead and the
# lane is clear.
name: lane-change
description: veh1 must change into lane 1 where connected veh2 drives beside it; veh2 NACKs the
  request while the paths conflict, and veh1 changes lanes once it has pulled ahead.
road: freeway_straight
duration_s: 90.0
step_s: 0.1
vehicles:
  - id: veh1
    type: carma
    lane: 0
    downtrack_m: 100
    speed_mps: 22
    route: freeway_straight
    config:
      operator: {engage_at_s: 2.0}
  - id: veh2
    type: carma
    lane: 1
    downtrack_m: 112
    speed_mps: 22
    route: freeway_straight
    config:
      operator: {engage_at_s: 2.0}
      guidance: {speed_cap_mps: 23.0}
