# The speed-harmonization scenario's routes (one per lane): generated once from carma.sim.roads
# (route_document of freeway_speed_zones, required lane = the vehicle's lane, SPEEDHARM off at the end).
name: speed_harmonization_lane0
description: 'Speed harmonization corridor: the 2-lane speed-zone freeway (65, 50,
  60 mph, then a 40 mph work zone from 2400 m), lane 0, 3 km; SPEEDHARM disabled from
  2900 m (past the work zone''s advisories); made from carma.sim.roads.route_document'
waypoints:
- latitude: 38.97001179
  longitude: -77.10001509
  altitude_m: 70.0
  upper_speed_limit_mph: 65
  lower_speed_limit_mph: 0
  lane_count: 2
  lane_width_m: 3.7
  reference_lane: 0
  required_lane: 0
  min_crosstrack_m: -1.85
  max_crosstrack_m: 5.55
  road_type: freeway
- latitude: 38.97064844
  longitude: -77.09919879
  altitude_m: 70.0
  upper_speed_limit_mph: 65
  lower_speed_limit_mph: 0
  lane_count: 2
  lane_width_m: 3.7
  reference_lane: 0
  required_lane: 0
  min_crosstrack_m: -1.85
  max_crosstrack_m: 5.55
  road_type: freeway
- latitude: 38.97128508
  longitude: -77.09838249
  altitude_m: 70.0
  upper_speed_limit_mph: 65
  lower_speed_limit_mph: 0
  lane_count: 2
  lane_width_m: 3.7
  reference_lane: 0
  required_lane: 0
  min_crosstrack_m: -1.85
  max_crosstrack_m: 5.55
  road_type: freeway
- latitude: 38.97192172
  longitude: -77.09756616
  altitude_m: 70.0
  upper_speed_limit_mph: 65
  lower_speed_limit_mph: 0
  lane_count: 2
  lane_width_m: 3.7
  reference_lane: 0
  required_lane: 0
  min_crosstrack_m: -1.85
  max_crosstrack_m: 5.55
  road_type: freeway
- latitude: 38.97255836
  longitude: -77.09674983
  altitude_m: 70.0
  upper_speed_limit_mph: 65
  lower_speed_limit_mph: 0
  lane_count: 2
  lane_width_m: 3.7
  reference_lane: 0
  required_lane: 0
  min_crosstrack_m: -1.85
  max_crosstrack_m: 5.55
  road_type: freeway
- latitude: 38.97319498
  longitude: -77.09593347
  altitude_m: 70.0
  upper_speed_limit_mph: 65
  lower_speed_limit_mph: 0
  lane_count: 2
  lane_width_m: 3.7
  reference_lane: 0
  required_lane: 0
  min_crosstrack_m: -1.85
  max_crosstrack_m: 5.55
  road_type: freeway
- latitude: 38.97383161
  longitude: -77.09511711
  altitude_m: 70.0
  upper_speed_limit_mph: 65
  lower_speed_limit_mph: 0
  lane_count: 2
  lane_width_m: 3.7
  reference_lane: 0
  required_lane: 0
  min_crosstrack_m: -1.85
  max_crosstrack_m: 5.55
  road_type: freeway
- latitude: 38.97446822
  longitude: -77.09430073
  altitude_m: 70.0
  upper_speed_limit_mph: 65
  lower_speed_limit_mph: 0
  lane_count: 2
  lane_width_m: 3.7
  reference_lane: 0
  required_lane: 0
  min_crosstrack_m: -1.85
  max_crosstrack_m: 5.55
  road_type: freeway
- latitude: 38.97510483
  longitude: -77.09348433
  altitude_m: 70.0
  upper_speed_limit_mph: 50
  lower_speed_limit_mph: 0
  lane_count: 2
  lane_width_m: 3.7
  reference_lane: 0
  required_lane: 0
  min_crosstrack_m: -1.85
  max_crosstrack_m: 5.55
  road_type: freeway
- latitude: 38.97574144
  longitude: -77.09266792
  altitude_m: 70.0
  upper_speed_limit_mph: 50
  lower_speed_limit_mph: 0
  lane_count: 2
  lane_width_m: 3.7
  reference_lane: 0
  required_lane: 0
  min_crosstrack_m: -1.85
  max_crosstrack_m: 5.55
  road_type: freeway
- latitude: 38.97637803
  longitude: -77.0918515
  altitude_m: 70.0
  upper_speed_limit_mph: 50
  lower_speed_limit_mph: 0
  lane_count: 2
  lane_width_m: 3.7
  reference_lane: 0
  required_lane: 0
  min_crosstrack_m: -1.85
  max_crosstrack_m: 5.55
  road_type: freeway
- latitude: 38.97701463
  longitude: -77.09103506
  altitude_m: 70.0
  upper_speed_limit_mph: 50
  lower_speed_limit_mph: 0
  lane_count: 2
  lane_width_m: 3.7
  reference_lane: 0
  required_lane: 0
  min_crosstrack_m: -1.85
  max_crosstrack_m: 5.55
  road_type: freeway
- latitude: 38.97765121
  longitude: -77.0902186
  altitude_m: 70.0
  upper_speed_limit_mph: 50
  lower_speed_limit_mph: 0
  lane_count: 2
  lane_width_m: 3.7
  reference_lane: 0
  required_lane: 0
  min_crosstrack_m: -1.85
  max_crosstrack_m: 5.55
  road_type: freeway
- latitude: 38.9782878
  longitude: -77.08940213
  altitude_m: 70.0
  upper_speed_limit_mph: 50
  lower_speed_limit_mph: 0
  lane_count: 2
  lane_width_m: 3.7
  reference_lane: 0
  required_lane: 0
  min_crosstrack_m: -1.85
  max_crosstrack_m: 5.55
  road_type: freeway
- latitude: 38.97892437
  longitude: -77.08858565
  altitude_m: 70.0
  upper_speed_limit_mph: 50
  lower_speed_limit_mph: 0
  lane_count: 2
  lane_width_m: 3.7
  reference_lane: 0
  required_lane: 0
  min_crosstrack_m: -1.85
  max_crosstrack_m: 5.55
  road_type: freeway
- latitude: 38.97956094
  longitude: -77.08776915
  altitude_m: 70.0
  upper_speed_limit_mph: 50
  lower_speed_limit_mph: 0
  lane_count: 2
  lane_width_m: 3.7
  reference_lane: 0
  required_lane: 0
  min_crosstrack_m: -1.85
  max_crosstrack_m: 5.55
  road_type: freeway
- latitude: 38.98019751
  longitude: -77.08695264
  altitude_m: 70.0
  upper_speed_limit_mph: 60
  lower_speed_limit_mph: 0
  lane_count: 2
  lane_width_m: 3.7
  reference_lane: 0
  required_lane: 0
  min_crosstrack_m: -1.85
  max_crosstrack_m: 5.55
  road_type: freeway
- latitude: 38.98083406
  longitude: -77.08613611
  altitude_m: 70.0
  upper_speed_limit_mph: 60
  lower_speed_limit_mph: 0
  lane_count: 2
  lane_width_m: 3.7
  reference_lane: 0
  required_lane: 0
  min_crosstrack_m: -1.85
  max_crosstrack_m: 5.55
  road_type: freeway
- latitude: 38.98147062
  longitude: -77.08531957
  altitude_m: 70.0
  upper_speed_limit_mph: 60
  lower_speed_limit_mph: 0
  lane_count: 2
  lane_width_m: 3.7
  reference_lane: 0
  required_lane: 0
  min_crosstrack_m: -1.85
  max_crosstrack_m: 5.55
  road_type: freeway
- latitude: 38.98210716
  longitude: -77.08450301
  altitude_m: 70.0
  upper_speed_limit_mph: 60
  lower_speed_limit_mph: 0
  lane_count: 2
  lane_width_m: 3.7
  reference_lane: 0
  required_lane: 0
  min_crosstrack_m: -1.85
  max_crosstrack_m: 5.55
  road_type: freeway
- latitude: 38.9827437
  longitude: -77.08368644
  altitude_m: 70.0
  upper_speed_limit_mph: 60
  lower_speed_limit_mph: 0
  lane_count: 2
  lane_width_m: 3.7
  reference_lane: 0
  required_lane: 0
  min_crosstrack_m: -1.85
  max_crosstrack_m: 5.55
  road_type: freeway
- latitude: 38.98338024
  longitude: -77.08286986
  altitude_m: 70.0
  upper_speed_limit_mph: 60
  lower_speed_limit_mph: 0
  lane_count: 2
  lane_width_m: 3.7
  reference_lane: 0
  required_lane: 0
  min_crosstrack_m: -1.85
  max_crosstrack_m: 5.55
  road_type: freeway
- latitude: 38.98401677
  longitude: -77.08205326
  altitude_m: 70.0
  upper_speed_limit_mph: 60
  lower_speed_limit_mph: 0
  lane_count: 2
  lane_width_m: 3.7
  reference_lane: 0
  required_lane: 0
  min_crosstrack_m: -1.85
  max_crosstrack_m: 5.55
  road_type: freeway
- latitude: 38.98465329
  longitude: -77.08123664
  altitude_m: 70.0
  upper_speed_limit_mph: 60
  lower_speed_limit_mph: 0
  lane_count: 2
  lane_width_m: 3.7
  reference_lane: 0
  required_lane: 0
  min_crosstrack_m: -1.85
  max_crosstrack_m: 5.55
  road_type: freeway
- latitude: 38.98528981
  longitude: -77.08042001
  altitude_m: 70.0
  upper_speed_limit_mph: 40
  lower_speed_limit_mph: 0
  lane_count: 2
  lane_width_m: 3.7
  reference_lane: 0
  required_lane: 0
  min_crosstrack_m: -1.85
  max_crosstrack_m: 5.55
  road_type: freeway
- latitude: 38.98592632
  longitude: -77.07960337
  altitude_m: 70.0
  upper_speed_limit_mph: 40
  lower_speed_limit_mph: 0
  lane_count: 2
  lane_width_m: 3.7
  reference_lane: 0
  required_lane: 0
  min_crosstrack_m: -1.85
  max_crosstrack_m: 5.55
  road_type: freeway
- latitude: 38.98656283
  longitude: -77.07878671
  altitude_m: 70.0
  upper_speed_limit_mph: 40
  lower_speed_limit_mph: 0
  lane_count: 2
  lane_width_m: 3.7
  reference_lane: 0
  required_lane: 0
  min_crosstrack_m: -1.85
  max_crosstrack_m: 5.55
  road_type: freeway
- latitude: 38.98719933
  longitude: -77.07797004
  altitude_m: 70.0
  upper_speed_limit_mph: 40
  lower_speed_limit_mph: 0
  lane_count: 2
  lane_width_m: 3.7
  reference_lane: 0
  required_lane: 0
  min_crosstrack_m: -1.85
  max_crosstrack_m: 5.55
  road_type: freeway
- latitude: 38.98783582
  longitude: -77.07715335
  altitude_m: 70.0
  upper_speed_limit_mph: 40
  lower_speed_limit_mph: 0
  lane_count: 2
  lane_width_m: 3.7
  reference_lane: 0
  required_lane: 0
  min_crosstrack_m: -1.85
  max_crosstrack_m: 5.55
  road_type: freeway
- latitude: 38.98847231
  longitude: -77.07633665
  altitude_m: 70.0
  upper_speed_limit_mph: 40
  lower_speed_limit_mph: 0
  lane_count: 2
  lane_width_m: 3.7
  reference_lane: 0
  required_lane: 0
  min_crosstrack_m: -1.85
  max_crosstrack_m: 5.55
  road_type: freeway
  disabled_guidance_algorithms:
  - SPEEDHARM
- latitude: 38.98910879
  longitude: -77.07551993
  altitude_m: 70.0
  upper_speed_limit_mph: 40
  lower_speed_limit_mph: 0
  lane_count: 2
  lane_width_m: 3.7
  reference_lane: 0
  required_lane: 0
  min_crosstrack_m: -1.85
  max_crosstrack_m: 5.55
  road_type: freeway
