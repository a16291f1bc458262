# One waypoint of an ActiveRoute, with every property of the route file in SI units.
# Its properties hold from it to the next waypoint. Lanes count from the right: 0 = rightmost.
float64 latitude_deg              # WGS-84
float64 longitude_deg
float64 altitude_m                # above the WGS-84 ellipsoid
float64 speed_limit_mps           # the route file's (upper) limit; overrides are separate
float64 minimum_speed_mps
uint8 lane_count
float64 lane_width_m
float64 min_crosstrack_m          # route bounds, relative to the route line at the segment start
float64 max_crosstrack_m
string road_type                  # freeway, highway, arterial, local, ramp, intersection, parking
int8 required_lane                # -1: none
int8 reference_lane               # -1: the waypoints lie on the roadbed's centre line
int8 reference_lane_end           # -1: none (the route line does not cross lanes)
uint8[] ending_lanes              # lanes that end at the next waypoint
uint8[] closed_lanes              # closed in the route file
string[] disabled_algorithms      # e.g. PLATOONING
string[] features
float64 nearest_mile_marker       # NaN: none
string label
