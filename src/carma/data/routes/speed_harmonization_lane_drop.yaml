# The speed-harmonization-lane-drop scenario's route: generated once from carma.sim.roads
# (route_document of freeway_lane_drop, lane 1, SPEEDHARM off from 2900 m).
name: speed_harmonization_lane_drop
description: 'Speed harmonization at a lane drop: the 2-lane freeway whose right lane
  closes at 2400 m (45 mph work zone from there), lane 1, 3 km; SPEEDHARM disabled
  from 2900 m (past the work zone''s advisories); made from carma.sim.roads.route_document'
waypoints:
- latitude: 38.97503536
  longitude: -77.09504527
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
- latitude: 38.97567204
  longitude: -77.09422895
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
- latitude: 38.9763087
  longitude: -77.09341261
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
- latitude: 38.97694537
  longitude: -77.09259626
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
- latitude: 38.97758202
  longitude: -77.09177989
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
- latitude: 38.97821867
  longitude: -77.09096351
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
- latitude: 38.97885532
  longitude: -77.09014712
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
- latitude: 38.97949195
  longitude: -77.08933071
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
- latitude: 38.98012859
  longitude: -77.08851429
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
- latitude: 38.98076521
  longitude: -77.08769785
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
- latitude: 38.98140183
  longitude: -77.08688139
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
- latitude: 38.98203845
  longitude: -77.08606493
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
- latitude: 38.98267506
  longitude: -77.08524844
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
- latitude: 38.98331166
  longitude: -77.08443195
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
- latitude: 38.98394826
  longitude: -77.08361543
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
- latitude: 38.98458485
  longitude: -77.08279891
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
- latitude: 38.98522144
  longitude: -77.08198237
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
- latitude: 38.98585802
  longitude: -77.08116581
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
- latitude: 38.98649459
  longitude: -77.08034924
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
- latitude: 38.98713116
  longitude: -77.07953266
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
- latitude: 38.98776773
  longitude: -77.07871606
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
- latitude: 38.98840428
  longitude: -77.07789944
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
- latitude: 38.98904084
  longitude: -77.07708281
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
- latitude: 38.98967738
  longitude: -77.07626617
  altitude_m: 70.0
  upper_speed_limit_mph: 65
  lower_speed_limit_mph: 0
  lane_count: 2
  lane_width_m: 3.7
  reference_lane: 1
  required_lane: 1
  ending_lanes:
  - 0
  min_crosstrack_m: -5.55
  max_crosstrack_m: 1.85
  road_type: freeway
- latitude: 38.99031392
  longitude: -77.07544951
  altitude_m: 70.0
  upper_speed_limit_mph: 45
  lower_speed_limit_mph: 0
  lane_count: 1
  lane_width_m: 3.7
  reference_lane: 0
  required_lane: 0
  min_crosstrack_m: -1.85
  max_crosstrack_m: 1.85
  road_type: freeway
- latitude: 38.99095046
  longitude: -77.07463284
  altitude_m: 70.0
  upper_speed_limit_mph: 45
  lower_speed_limit_mph: 0
  lane_count: 1
  lane_width_m: 3.7
  reference_lane: 0
  required_lane: 0
  min_crosstrack_m: -1.85
  max_crosstrack_m: 1.85
  road_type: freeway
- latitude: 38.99158698
  longitude: -77.07381615
  altitude_m: 70.0
  upper_speed_limit_mph: 45
  lower_speed_limit_mph: 0
  lane_count: 1
  lane_width_m: 3.7
  reference_lane: 0
  required_lane: 0
  min_crosstrack_m: -1.85
  max_crosstrack_m: 1.85
  road_type: freeway
- latitude: 38.99222351
  longitude: -77.07299945
  altitude_m: 70.0
  upper_speed_limit_mph: 45
  lower_speed_limit_mph: 0
  lane_count: 1
  lane_width_m: 3.7
  reference_lane: 0
  required_lane: 0
  min_crosstrack_m: -1.85
  max_crosstrack_m: 1.85
  road_type: freeway
- latitude: 38.99286002
  longitude: -77.07218273
  altitude_m: 70.0
  upper_speed_limit_mph: 45
  lower_speed_limit_mph: 0
  lane_count: 1
  lane_width_m: 3.7
  reference_lane: 0
  required_lane: 0
  min_crosstrack_m: -1.85
  max_crosstrack_m: 1.85
  road_type: freeway
- latitude: 38.99349653
  longitude: -77.071366
  altitude_m: 70.0
  upper_speed_limit_mph: 45
  lower_speed_limit_mph: 0
  lane_count: 1
  lane_width_m: 3.7
  reference_lane: 0
  required_lane: 0
  min_crosstrack_m: -1.85
  max_crosstrack_m: 1.85
  road_type: freeway
  disabled_guidance_algorithms:
  - SPEEDHARM
- latitude: 38.99413304
  longitude: -77.07054926
  altitude_m: 70.0
  upper_speed_limit_mph: 45
  lower_speed_limit_mph: 0
  lane_count: 1
  lane_width_m: 3.7
  reference_lane: 0
  required_lane: 0
  min_crosstrack_m: -1.85
  max_crosstrack_m: 1.85
  road_type: freeway
  disabled_guidance_algorithms:
  - SPEEDHARM
