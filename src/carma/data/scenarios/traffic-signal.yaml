# A CARMA vehicle with the TrafficSignal plug-in approaches a fixed-time signalized
# intersection whose RSU (signal_controller app) drives the signal heads and broadcasts
# SPAT (10 Hz) and MAP (1 Hz); human traffic in both lanes stops on red.
# The MAP lane points are the centres of road lanes 0 and 1 at the stop line (600 m) and
# 250 m upstream, and the reference point the stop line mid-road (carma.sim.roads
# ARTERIAL_SIGNAL: Road.stop_line_point, Road.to_geodetic); a test checks them.
name: traffic-signal
description: CARMA vehicle veh1 on the arterial approach (40 mph) to the signal at 600 m,
  run by an RSU signal controller (fixed time, 30 s green, 4 s yellow, 2 s all red, 20 s
  cross-street green); SPAT/MAP over DSRC; human traffic in both lanes.
road: arterial_signal
duration_s: 80.0
step_s: 0.1
infrastructure:
  - id: rsu1
    downtrack_m: 600
    offset_m: 10
    apps:
      - app: signal_controller
        mode: fixed_time
        intersection_id: 1001
        offset_s: 0.0
        ref_latitude_deg: 38.96131702
        ref_longitude_deg: -77.14924183
        ref_elevation_m: 95.0
        lane_width_m: 3.5
        phases:
          - {groups: [2], green_s: 30, yellow_s: 4, all_red_s: 2}
          - {groups: [4], green_s: 20, yellow_s: 4, all_red_s: 2}
        lanes:
          - {lane_id: 1, signal_group: 2, stop_latitude_deg: 38.96131976, stop_longitude_deg: -77.14922195,
             upstream_latitude_deg: 38.95910205, upstream_longitude_deg: -77.14872107}
          - {lane_id: 2, signal_group: 2, stop_latitude_deg: 38.96131428, stop_longitude_deg: -77.14926171,
             upstream_latitude_deg: 38.95909658, upstream_longitude_deg: -77.14876083}
vehicles:
  - id: veh1
    type: carma
    lane: 0
    downtrack_m: 100
    speed_mps: 15
    route: arterial_signal
    config: {}
traffic:
  mobil: {politeness: 0.3}
  flows:
    - {lane: 0, rate_vph: 400, entry_speed_mps: 15}
    - {lane: 1, rate_vph: 400, entry_speed_mps: 15}
