# Route node's report at the host-state rate: /<vehicle>/environment/route_state.
# Route space: downtrack along the straight segments between waypoints, crosstrack positive left.
uint8 LOADING_ROUTES=0
uint8 ROUTE_SELECTION=1
uint8 WAITING_TO_START=2
uint8 FOLLOWING_ROUTE=3
std_msgs/Header header
uint8 state
string route_name             # empty when no route is selected
bool position_valid           # false until a host position was located on the selected route
float64 route_length_m
float64 downtrack_m
float64 crosstrack_m
uint32 segment_index          # segment i joins waypoints i and i+1
float64 segment_downtrack_m   # distance along the current segment
int8 lane_index               # 0 = rightmost lane, -1 outside the roadbed
uint8 lane_count
float64 lane_width_m
int8 required_lane            # -1 when the segment requires no lane
bool in_bounds                # crosstrack within the segment's min/max crosstrack
float64 speed_limit_mps       # includes infrastructure overrides in force
float64 minimum_speed_mps
string road_type
string[] disabled_algorithms  # e.g. PLATOONING, SPEEDHARM
uint8[] closed_lanes          # from the route file and lane-closure overrides
