# The speed-harmonization scenario's routes (one per lane): generated once from carma.sim.roads
# (route_document of freeway_speed_zones, required lane = the vehicle's lane, SPEEDHARM off at the end).
name: speed_harmonization_lane1
description: 'Speed harmonization corridor: the 2-lane speed-zone freeway (65, 50,
  60 mph, then a 40 mph work zone from 2400 m), lane 1, 3 km; SPEEDHARM disabled from
  2900 m (past the work zone''s advisories); made from carma.sim.roads.route_document'
waypoints:
- latitude: 38.97003537
  longitude: -77.10004526
  altitude_m: 70.0
  upper_speed_limit_mph: 65
  lower_speed_limit_mph: 0
  lane_count: 2
  lane_width_m: 3.7
  reference_lane: 1
  required_lane: 1
  min_crosstrack_m: -5.55
  max_crosstrack_m: 1.85
  road_type: freeway
- latitude: 38.97067202
  longitude: -77.09922897
  altitude_m: 70.0
  upper_speed_limit_mph: 65
  lower_speed_limit_mph: 0
  lane_count: 2
  lane_width_m: 3.7
  reference_lane: 1
  required_lane: 1
  min_crosstrack_m: -5.55
  max_crosstrack_m: 1.85
  road_type: freeway
- latitude: 38.97130866
  longitude: -77.09841266
  altitude_m: 70.0
  upper_speed_limit_mph: 65
  lower_speed_limit_mph: 0
  lane_count: 2
  lane_width_m: 3.7
  reference_lane: 1
  required_lane: 1
  min_crosstrack_m: -5.55
  max_crosstrack_m: 1.85
  road_type: freeway
- latitude: 38.9719453
  longitude: -77.09759634
  altitude_m: 70.0
  upper_speed_limit_mph: 65
  lower_speed_limit_mph: 0
  lane_count: 2
  lane_width_m: 3.7
  reference_lane: 1
  required_lane: 1
  min_crosstrack_m: -5.55
  max_crosstrack_m: 1.85
  road_type: freeway
- latitude: 38.97258193
  longitude: -77.09678
  altitude_m: 70.0
  upper_speed_limit_mph: 65
  lower_speed_limit_mph: 0
  lane_count: 2
  lane_width_m: 3.7
  reference_lane: 1
  required_lane: 1
  min_crosstrack_m: -5.55
  max_crosstrack_m: 1.85
  road_type: freeway
- latitude: 38.97321856
  longitude: -77.09596365
  altitude_m: 70.0
  upper_speed_limit_mph: 65
  lower_speed_limit_mph: 0
  lane_count: 2
  lane_width_m: 3.7
  reference_lane: 1
  required_lane: 1
  min_crosstrack_m: -5.55
  max_crosstrack_m: 1.85
  road_type: freeway
- latitude: 38.97385518
  longitude: -77.09514728
  altitude_m: 70.0
  upper_speed_limit_mph: 65
  lower_speed_limit_mph: 0
  lane_count: 2
  lane_width_m: 3.7
  reference_lane: 1
  required_lane: 1
  min_crosstrack_m: -5.55
  max_crosstrack_m: 1.85
  road_type: freeway
- latitude: 38.9744918
  longitude: -77.0943309
  altitude_m: 70.0
  upper_speed_limit_mph: 65
  lower_speed_limit_mph: 0
  lane_count: 2
  lane_width_m: 3.7
  reference_lane: 1
  required_lane: 1
  min_crosstrack_m: -5.55
  max_crosstrack_m: 1.85
  road_type: freeway
- latitude: 38.97512841
  longitude: -77.09351451
  altitude_m: 70.0
  upper_speed_limit_mph: 50
  lower_speed_limit_mph: 0
  lane_count: 2
  lane_width_m: 3.7
  reference_lane: 1
  required_lane: 1
  min_crosstrack_m: -5.55
  max_crosstrack_m: 1.85
  road_type: freeway
- latitude: 38.97576502
  longitude: -77.0926981
  altitude_m: 70.0
  upper_speed_limit_mph: 50
  lower_speed_limit_mph: 0
  lane_count: 2
  lane_width_m: 3.7
  reference_lane: 1
  required_lane: 1
  min_crosstrack_m: -5.55
  max_crosstrack_m: 1.85
  road_type: freeway
- latitude: 38.97640161
  longitude: -77.09188167
  altitude_m: 70.0
  upper_speed_limit_mph: 50
  lower_speed_limit_mph: 0
  lane_count: 2
  lane_width_m: 3.7
  reference_lane: 1
  required_lane: 1
  min_crosstrack_m: -5.55
  max_crosstrack_m: 1.85
  road_type: freeway
- latitude: 38.97703821
  longitude: -77.09106523
  altitude_m: 70.0
  upper_speed_limit_mph: 50
  lower_speed_limit_mph: 0
  lane_count: 2
  lane_width_m: 3.7
  reference_lane: 1
  required_lane: 1
  min_crosstrack_m: -5.55
  max_crosstrack_m: 1.85
  road_type: freeway
- latitude: 38.97767479
  longitude: -77.09024878
  altitude_m: 70.0
  upper_speed_limit_mph: 50
  lower_speed_limit_mph: 0
  lane_count: 2
  lane_width_m: 3.7
  reference_lane: 1
  required_lane: 1
  min_crosstrack_m: -5.55
  max_crosstrack_m: 1.85
  road_type: freeway
- latitude: 38.97831138
  longitude: -77.08943231
  altitude_m: 70.0
  upper_speed_limit_mph: 50
  lower_speed_limit_mph: 0
  lane_count: 2
  lane_width_m: 3.7
  reference_lane: 1
  required_lane: 1
  min_crosstrack_m: -5.55
  max_crosstrack_m: 1.85
  road_type: freeway
- latitude: 38.97894795
  longitude: -77.08861583
  altitude_m: 70.0
  upper_speed_limit_mph: 50
  lower_speed_limit_mph: 0
  lane_count: 2
  lane_width_m: 3.7
  reference_lane: 1
  required_lane: 1
  min_crosstrack_m: -5.55
  max_crosstrack_m: 1.85
  road_type: freeway
- latitude: 38.97958452
  longitude: -77.08779933
  altitude_m: 70.0
  upper_speed_limit_mph: 50
  lower_speed_limit_mph: 0
  lane_count: 2
  lane_width_m: 3.7
  reference_lane: 1
  required_lane: 1
  min_crosstrack_m: -5.55
  max_crosstrack_m: 1.85
  road_type: freeway
- latitude: 38.98022109
  longitude: -77.08698282
  altitude_m: 70.0
  upper_speed_limit_mph: 60
  lower_speed_limit_mph: 0
  lane_count: 2
  lane_width_m: 3.7
  reference_lane: 1
  required_lane: 1
  min_crosstrack_m: -5.55
  max_crosstrack_m: 1.85
  road_type: freeway
- latitude: 38.98085764
  longitude: -77.08616629
  altitude_m: 70.0
  upper_speed_limit_mph: 60
  lower_speed_limit_mph: 0
  lane_count: 2
  lane_width_m: 3.7
  reference_lane: 1
  required_lane: 1
  min_crosstrack_m: -5.55
  max_crosstrack_m: 1.85
  road_type: freeway
- latitude: 38.9814942
  longitude: -77.08534975
  altitude_m: 70.0
  upper_speed_limit_mph: 60
  lower_speed_limit_mph: 0
  lane_count: 2
  lane_width_m: 3.7
  reference_lane: 1
  required_lane: 1
  min_crosstrack_m: -5.55
  max_crosstrack_m: 1.85
  road_type: freeway
- latitude: 38.98213074
  longitude: -77.08453319
  altitude_m: 70.0
  upper_speed_limit_mph: 60
  lower_speed_limit_mph: 0
  lane_count: 2
  lane_width_m: 3.7
  reference_lane: 1
  required_lane: 1
  min_crosstrack_m: -5.55
  max_crosstrack_m: 1.85
  road_type: freeway
- latitude: 38.98276728
  longitude: -77.08371662
  altitude_m: 70.0
  upper_speed_limit_mph: 60
  lower_speed_limit_mph: 0
  lane_count: 2
  lane_width_m: 3.7
  reference_lane: 1
  required_lane: 1
  min_crosstrack_m: -5.55
  max_crosstrack_m: 1.85
  road_type: freeway
- latitude: 38.98340382
  longitude: -77.08290003
  altitude_m: 70.0
  upper_speed_limit_mph: 60
  lower_speed_limit_mph: 0
  lane_count: 2
  lane_width_m: 3.7
  reference_lane: 1
  required_lane: 1
  min_crosstrack_m: -5.55
  max_crosstrack_m: 1.85
  road_type: freeway
- latitude: 38.98404035
  longitude: -77.08208343
  altitude_m: 70.0
  upper_speed_limit_mph: 60
  lower_speed_limit_mph: 0
  lane_count: 2
  lane_width_m: 3.7
  reference_lane: 1
  required_lane: 1
  min_crosstrack_m: -5.55
  max_crosstrack_m: 1.85
  road_type: freeway
- latitude: 38.98467687
  longitude: -77.08126682
  altitude_m: 70.0
  upper_speed_limit_mph: 60
  lower_speed_limit_mph: 0
  lane_count: 2
  lane_width_m: 3.7
  reference_lane: 1
  required_lane: 1
  min_crosstrack_m: -5.55
  max_crosstrack_m: 1.85
  road_type: freeway
- latitude: 38.98531339
  longitude: -77.08045019
  altitude_m: 70.0
  upper_speed_limit_mph: 40
  lower_speed_limit_mph: 0
  lane_count: 2
  lane_width_m: 3.7
  reference_lane: 1
  required_lane: 1
  min_crosstrack_m: -5.55
  max_crosstrack_m: 1.85
  road_type: freeway
- latitude: 38.9859499
  longitude: -77.07963354
  altitude_m: 70.0
  upper_speed_limit_mph: 40
  lower_speed_limit_mph: 0
  lane_count: 2
  lane_width_m: 3.7
  reference_lane: 1
  required_lane: 1
  min_crosstrack_m: -5.55
  max_crosstrack_m: 1.85
  road_type: freeway
- latitude: 38.98658641
  longitude: -77.07881689
  altitude_m: 70.0
  upper_speed_limit_mph: 40
  lower_speed_limit_mph: 0
  lane_count: 2
  lane_width_m: 3.7
  reference_lane: 1
  required_lane: 1
  min_crosstrack_m: -5.55
  max_crosstrack_m: 1.85
  road_type: freeway
- latitude: 38.98722291
  longitude: -77.07800021
  altitude_m: 70.0
  upper_speed_limit_mph: 40
  lower_speed_limit_mph: 0
  lane_count: 2
  lane_width_m: 3.7
  reference_lane: 1
  required_lane: 1
  min_crosstrack_m: -5.55
  max_crosstrack_m: 1.85
  road_type: freeway
- latitude: 38.9878594
  longitude: -77.07718352
  altitude_m: 70.0
  upper_speed_limit_mph: 40
  lower_speed_limit_mph: 0
  lane_count: 2
  lane_width_m: 3.7
  reference_lane: 1
  required_lane: 1
  min_crosstrack_m: -5.55
  max_crosstrack_m: 1.85
  road_type: freeway
- latitude: 38.98849589
  longitude: -77.07636682
  altitude_m: 70.0
  upper_speed_limit_mph: 40
  lower_speed_limit_mph: 0
  lane_count: 2
  lane_width_m: 3.7
  reference_lane: 1
  required_lane: 1
  min_crosstrack_m: -5.55
  max_crosstrack_m: 1.85
  road_type: freeway
  disabled_guidance_algorithms:
  - SPEEDHARM
- latitude: 38.98913238
  longitude: -77.0755501
  altitude_m: 70.0
  upper_speed_limit_mph: 40
  lower_speed_limit_mph: 0
  lane_count: 2
  lane_width_m: 3.7
  reference_lane: 1
  required_lane: 1
  min_crosstrack_m: -5.55
  max_crosstrack_m: 1.85
  road_type: freeway
