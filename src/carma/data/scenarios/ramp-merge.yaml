# Issue 12 (item 3): cooperative ramp merge on freeway_ihp (the Integrated Highway Prototype's
# road, without the platoon).  The on-ramp (lane 0) runs beside the freeway behind a barrier until
# 1000 m and is an acceleration lane to 1400 m.  An RSU ramp meter (infrastructure node rsu_ramp,
# its antenna at 900 m) stands on the ramp at 800 m: it broadcasts INFO at 2 Hz, meters the CARMA
# vehicle veh1 (CooperativeMerge plug-in) down to about 2.2 m/s at the meter, holds it, and
# releases it so that it reaches the merge point (1100 m) when its roadside detector (the whole
# freeway upstream: what reaches the merge point while veh1 drives there) and the BSMs it hears
# show a safe gap in lane 1.  IDM/MOBIL human traffic fills lanes 1 and 2.  docs/COOPERATIVE_MERGE.md.
name: ramp-merge
description: An RSU ramp meter holds the CARMA vehicle veh1 at the meter on the ramp and releases it
  into a safe gap of the human mainline traffic (merge point 1100 m, acceleration lane to 1400 m).
road: freeway_ihp
duration_s: 90.0
step_s: 0.1
radio:
  dsrc: {range_m: 500.0}  # the RSU hears the vehicle from before the meter to the end of the merge zone
infrastructure:
  - id: rsu_ramp
    downtrack_m: 900.0
    offset_m: -6.0
    apps:
      - {app: ramp_meter, ramp_route: freeway_ihp_lane0, mainline_route: freeway_ihp, meter_downtrack_m: 800.0,
         merge_downtrack_m: 1100.0, merge_length_m: 300.0, ramp_speed_limit_mps: 20.1,
         ramp_limit_end_downtrack_m: 900.0, detector_upstream_m: 1100.0}
vehicles:
  - id: veh1
    type: carma
    lane: 0
    downtrack_m: 600
    speed_mps: 18
    route: freeway_ihp_lane0
    config: {operator: {engage_at_s: 1.0, plugins_on: [CooperativeMerge]}}
traffic:
  initial: {vehicles_per_km: 10, speed_mps: 27, lanes: [1, 2]}
  flows:
    - {lane: 1, rate_vph: 1100, entry_speed_mps: 27}
    - {lane: 2, rate_vph: 900, entry_speed_mps: 29}
