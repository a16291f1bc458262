# Issue 12 (item 5): the Integrated Highway Prototype (the seed's "System Behavior"): platooning,
# speed harmonization and cooperative ramp merge in one run on freeway_ihp.  A platoon of four
# CARMA vehicles (veh0 leads) forms in lane 1 and runs under the
# speed harmonization server sh_server (reached over the cellular link), which slows it ahead of
# the 40 mph work zone from 2200 m.  veh4 comes up the on-ramp (lane 0, a separate road until
# 1000 m, acceleration lane to 1400 m): the RSU ramp meter rsu_ramp (meter at 800 m, merge point
# 1100 m) brings it to about 2.2 m/s at the meter, holds it, and releases it so that it reaches
# the merge point just behind the platoon's end, which it learns from the platoon leader's INFO
# broadcasts; once in lane 1, veh4's Platooning plug-in joins the platoon at the rear.  In the
# merging vehicle three plug-ins take turns (CooperativeMerge, then Platooning, with Cruising and
# RouteFollowing filling the rest), as the seed describes.  IDM/MOBIL human traffic in both lanes.
name: ihp
description: A speed-harmonized CARMA platoon is joined at its end by a CARMA vehicle that an RSU
  ramp meter releases from the on-ramp into the slot behind it; human traffic in both lanes.
road: freeway_ihp
duration_s: 90.0
step_s: 0.1
radio:
  dsrc: {range_m: 500.0}
  cellular: {setup_delay_s: 3.0, latency_s: 0.06, jitter_s: 0.02, loss: 0.0}
infrastructure:
  - id: sh_server
    downtrack_m: 2200.0
    offset_m: 25.0
    apps:
      - {app: speed_harmonization, route: freeway_ihp, bottleneck_downtrack_m: 2200.0,
         bottleneck_length_m: 800.0, control_distance_m: 1200.0, advisory_decel_mps2: 0.3}
  - id: rsu_ramp
    downtrack_m: 1000.0
    offset_m: -6.0
    apps:
      - {app: ramp_meter, ramp_route: freeway_ihp_lane0, mainline_route: freeway_ihp, meter_downtrack_m: 800.0,
         merge_downtrack_m: 1100.0, merge_length_m: 300.0, ramp_speed_limit_mps: 20.1,
         ramp_limit_end_downtrack_m: 900.0, detector_upstream_m: 1100.0, time_gap_s: 0.8, join_time_gap_s: 0.8}
vehicles:
  - {id: veh0, type: carma, lane: 1, downtrack_m: 260.0, speed_mps: 25, route: freeway_ihp,
     config: {operator: {engage_at_s: 1.0, plugins_on: [Platooning, SpeedHarmonization]},
              guidance: {plugin_params: {SpeedHarmonization: {server_url: "cellular://sh_server"}}}}}
  - {id: veh1, type: carma, lane: 1, downtrack_m: 225.0, speed_mps: 25, route: freeway_ihp,
     config: &member {operator: {engage_at_s: 1.0, plugins_on: [Platooning, SpeedHarmonization]},
                      guidance: {plugin_params: {SpeedHarmonization: {server_url: "cellular://sh_server"}}}}}
  - {id: veh2, type: carma, lane: 1, downtrack_m: 190.0, speed_mps: 25, route: freeway_ihp, config: *member}
  - {id: veh3, type: carma, lane: 1, downtrack_m: 155.0, speed_mps: 25, route: freeway_ihp, config: *member}
  - {id: veh4, type: carma, lane: 0, downtrack_m: 600.0, speed_mps: 18, route: freeway_ihp_lane0,
     config: {operator: {engage_at_s: 1.0, plugins_on: [CooperativeMerge, Platooning]}}}
traffic:
  initial: {vehicles_per_km: 4, speed_mps: 27, lanes: [2]}
  flows:
    - {lane: 1, rate_vph: 400, entry_speed_mps: 25}
    - {lane: 2, rate_vph: 600, entry_speed_mps: 28}
