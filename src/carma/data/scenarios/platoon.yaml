# Issue 11's platoon life cycle with 6 CARMA vehicles running the Platooning plug-in.
# They start scattered over both lanes of the 6 km freeway at different speeds.  The route
# requires lane 0, so those in lane 1 change lanes when there is room; every lone vehicle
# that finds a platoon's rear just ahead of it asks to join at the rear, and they form one
# platoon behind veh0, whose operator holds it at 25 m/s (the road allows 29 m/s, so the
# others can catch up).  At 100 s veh0 runs the reference's standard disturbance (to 20 m/s at
# 2 m/s^2, 20 s, back at 1 m/s^2).  At 150 s veh3's operator turns Platooning off: it leaves
# (DEPART), and since it stays in the lane, the members behind it split off and join again
# behind it.  At 175 s the leader's operator turns Platooning off: veh0 leaves last and hands
# the platoon to the next member.
name: platoon
description: 6 CARMA vehicles scattered over two lanes find each other and form one platoon by
  joining at the rear; the leader runs the standard disturbance, a member leaves, then the
  leader leaves and hands the platoon over.
road: freeway_long
duration_s: 200.0
step_s: 0.1
vehicles:
  - {id: veh0, type: carma, lane: 0, downtrack_m: 420.0, speed_mps: 25,
     config: {operator: {engage_at_s: 1.0, plugins_on: [Platooning], speed_limits: [{at_s: 0.0, speed_mps: 25.0}],
                         plugin_changes: [{at_s: 175.0, plugin: Platooning, active: false}]}}}
  - {id: veh1, type: carma, lane: 1, downtrack_m: 360.0, speed_mps: 26,
     config: &platooning {operator: {engage_at_s: 1.0, plugins_on: [Platooning]}}}
  - {id: veh2, type: carma, lane: 0, downtrack_m: 300.0, speed_mps: 25, config: *platooning}
  - {id: veh3, type: carma, lane: 1, downtrack_m: 230.0, speed_mps: 27,
     config: {operator: {engage_at_s: 1.0, plugins_on: [Platooning],
                         plugin_changes: [{at_s: 150.0, plugin: Platooning, active: false}]}}}
  - {id: veh4, type: carma, lane: 0, downtrack_m: 170.0, speed_mps: 26, config: *platooning}
  - {id: veh5, type: carma, lane: 1, downtrack_m: 100.0, speed_mps: 28, config: *platooning}
events:
  - {type: speed_disturbance, vehicle: veh0, at_s: 100, target_speed_mps: 20, change_rate_mps2: 2.0,
     hold_s: 20, return_rate_mps2: 1.0, return_speed_mps: 25}
