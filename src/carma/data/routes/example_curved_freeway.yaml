# Example route: a two-lane freeway that runs 300 m east, bends 90 degrees left on a
# 400 m radius (waypoints every 20 m along the curve) and runs 300 m north.
# Hand-written to show the route-file format; see README.md in this directory.
#
# Waypoints lie on the centre line of the roadbed (no reference_lane), so with two
# 3.7 m lanes lane 0 (right) is centred at crosstrack -1.85 m and lane 1 at +1.85 m.
# A waypoint's properties hold from it to the next waypoint.
name: example_curved_freeway
description: Two-lane freeway with a 90-degree curve (R 400 m); slower and no platooning on the curve
defaults:
  altitude_m: 90.0
  upper_speed_limit_mph: 55
  lower_speed_limit_mph: 0
  lane_count: 2
  lane_width_m: 3.7
  min_crosstrack_m: -4.7        # the roadbed is -3.7..3.7 m; 1 m of shoulder each side
  max_crosstrack_m: 4.7
  road_type: freeway
waypoints:
  - latitude: 38.95600000
    longitude: -77.14800000
    name: start
    nearest_mile_marker: 12.0
  - latitude: 38.95599999
    longitude: -77.14684635
  - latitude: 38.95599998
    longitude: -77.14569270
  - latitude: 38.95599995
    longitude: -77.14453904
    name: curve entry
    upper_speed_limit: 45 mph      # unit written after the number
    disabled_guidance_algorithms: [PLATOONING]
    features: [curve warning sign, 45 mph advisory]
  - latitude: 38.95600457
    longitude: -77.14430532
    upper_speed_limit: 45 mph
    disabled_guidance_algorithms: [PLATOONING]
  - latitude: 38.95601842
    longitude: -77.14407219
    upper_speed_limit: 45 mph
    disabled_guidance_algorithms: [PLATOONING]
  - latitude: 38.95604148
    longitude: -77.14384026
    upper_speed_limit: 45 mph
    disabled_guidance_algorithms: [PLATOONING]
  - latitude: 38.95607367
    longitude: -77.14361013
    upper_speed_limit: 45 mph
    disabled_guidance_algorithms: [PLATOONING]
  - latitude: 38.95611493
    longitude: -77.14338237
    upper_speed_limit: 45 mph
    disabled_guidance_algorithms: [PLATOONING]
  - latitude: 38.95616514
    longitude: -77.14315759
    upper_speed_limit: 45 mph
    disabled_guidance_algorithms: [PLATOONING]
  - latitude: 38.95622417
    longitude: -77.14293635
    upper_speed_limit: 45 mph
    disabled_guidance_algorithms: [PLATOONING]
  - latitude: 38.95629188
    longitude: -77.14271922
    upper_speed_limit: 45 mph
    disabled_guidance_algorithms: [PLATOONING]
  - latitude: 38.95636809
    longitude: -77.14250677
    upper_speed_limit: 45 mph
    disabled_guidance_algorithms: [PLATOONING]
  - latitude: 38.95645260
    longitude: -77.14229953
    upper_speed_limit: 45 mph
    disabled_guidance_algorithms: [PLATOONING]
  - latitude: 38.95654520
    longitude: -77.14209804
    upper_speed_limit: 45 mph
    disabled_guidance_algorithms: [PLATOONING]
  - latitude: 38.95664564
    longitude: -77.14190281
    upper_speed_limit: 45 mph
    disabled_guidance_algorithms: [PLATOONING]
  - latitude: 38.95675368
    longitude: -77.14171435
    upper_speed_limit: 45 mph
    disabled_guidance_algorithms: [PLATOONING]
  - latitude: 38.95686903
    longitude: -77.14153314
    upper_speed_limit: 45 mph
    disabled_guidance_algorithms: [PLATOONING]
  - latitude: 38.95699140
    longitude: -77.14135964
    upper_speed_limit: 45 mph
    disabled_guidance_algorithms: [PLATOONING]
  - latitude: 38.95712048
    longitude: -77.14119430
    upper_speed_limit: 45 mph
    disabled_guidance_algorithms: [PLATOONING]
  - latitude: 38.95725592
    longitude: -77.14103755
    upper_speed_limit: 45 mph
    disabled_guidance_algorithms: [PLATOONING]
  - latitude: 38.95739740
    longitude: -77.14088978
    upper_speed_limit: 45 mph
    disabled_guidance_algorithms: [PLATOONING]
  - latitude: 38.95754453
    longitude: -77.14075139
    upper_speed_limit: 45 mph
    disabled_guidance_algorithms: [PLATOONING]
  - latitude: 38.95769695
    longitude: -77.14062271
    upper_speed_limit: 45 mph
    disabled_guidance_algorithms: [PLATOONING]
  - latitude: 38.95785426
    longitude: -77.14050408
    upper_speed_limit: 45 mph
    disabled_guidance_algorithms: [PLATOONING]
  - latitude: 38.95801606
    longitude: -77.14039581
    upper_speed_limit: 45 mph
    disabled_guidance_algorithms: [PLATOONING]
  - latitude: 38.95818193
    longitude: -77.14029818
    upper_speed_limit: 45 mph
    disabled_guidance_algorithms: [PLATOONING]
  - latitude: 38.95835145
    longitude: -77.14021143
    upper_speed_limit: 45 mph
    disabled_guidance_algorithms: [PLATOONING]
  - latitude: 38.95852418
    longitude: -77.14013579
    upper_speed_limit: 45 mph
    disabled_guidance_algorithms: [PLATOONING]
  - latitude: 38.95869969
    longitude: -77.14007145
    upper_speed_limit: 45 mph
    disabled_guidance_algorithms: [PLATOONING]
  - latitude: 38.95887751
    longitude: -77.14001857
    upper_speed_limit: 45 mph
    disabled_guidance_algorithms: [PLATOONING]
  - latitude: 38.95905719
    longitude: -77.13997731
    upper_speed_limit: 45 mph
    disabled_guidance_algorithms: [PLATOONING]
  - latitude: 38.95923828
    longitude: -77.13994775
    upper_speed_limit: 45 mph
    disabled_guidance_algorithms: [PLATOONING]
  - latitude: 38.95942030
    longitude: -77.13992997
    upper_speed_limit: 45 mph
    disabled_guidance_algorithms: [PLATOONING]
  - latitude: 38.95960280
    longitude: -77.13992403
    name: curve exit
  - latitude: 38.96050357
    longitude: -77.13992392
  - latitude: 38.96140433
    longitude: -77.13992382
    required_lane: 0               # keep right for the exit
    features: [exit 13 ahead]
  - latitude: 38.96230510
    longitude: -77.13992372
    name: end
    required_lane: 0
