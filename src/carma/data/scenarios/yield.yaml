# Issue 6 acceptance: a connected vehicle's path crosses the host's plan; the host yields.
# veh2 (lane 0, slightly ahead) must move into lane 1, where veh1 drives faster behind it.
# veh1 does not object to lane-change requests (respond_to_requests: false), so veh2's
# broadcast request stands; veh1's conflict detector finds veh2's path crossing its plan and
# the Yield plug-in slows veh1 down.  No collision.
name: yield
description: Connected veh2 cuts into veh1's lane ahead of it; veh1's conflict detector sees veh2's
  path cross its plan and Yield slows veh1 so that no collision happens.
road: freeway_straight
duration_s: 60.0
step_s: 0.1
vehicles:
  - id: veh1
    type: carma
    lane: 1
    downtrack_m: 100
    speed_mps: 26
    route: freeway_straight
    config:
      operator: {engage_at_s: 1.0}
      guidance:
        plugin_params:
          LaneChange: {respond_to_requests: false}
  - id: veh2
    type: carma
    lane: 0
    downtrack_m: 190
    speed_mps: 20
    route: freeway_straight
    config:
      operator: {engage_at_s: 1.0}
      guidance: {speed_cap_mps: 20.0}
