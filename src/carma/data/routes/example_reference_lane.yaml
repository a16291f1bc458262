# Example route: a short straight arterial whose waypoints follow the centre of lane 1
# (reference_lane: 1), e.g. surveyed by driving that lane.  Lane 0 is then centred at
# crosstrack -3.5 m, lane 1 at 0, lane 2 at +3.5 m.  Speeds carry their unit in the key
# (upper_speed_limit_kph) or after the number ("40 km/h").
name: example_reference_lane
description: 600 m straight three-lane arterial, waypoints on the centre of lane 1
defaults:
  altitude_m: 85.0
  lane_count: 3
  lane_width_m: 3.5
  reference_lane: 1
  min_crosstrack_m: -5.25
  max_crosstrack_m: 5.25
  road_type: arterial
waypoints:
  - latitude: 38.95000000
    longitude: -77.15000000
    upper_speed_limit_kph: 60
    name: start
  - latitude: 38.95180000
    longitude: -77.15000000
    upper_speed_limit_kph: 60
    closed_lanes: [2]
    features: [work zone, left lane closed]
  - latitude: 38.95360000
    longitude: -77.15000000
    upper_speed_limit: 40 km/h
    required_lane: 0
    disabled_guidance_algorithms: [PLATOONING, SPEEDHARM]
    features: [right turn at the signal]
  - latitude: 38.95540000
    longitude: -77.15000000
    upper_speed_limit: 40 km/h
    name: end
