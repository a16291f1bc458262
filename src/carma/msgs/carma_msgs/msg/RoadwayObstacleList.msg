# Every tracked object in route space, and the host's own place: /<vehicle>/environment/roadway_obstacles.
std_msgs/Header header
string route_name
bool host_valid                 # false while the host is not located on a route
float64 host_downtrack_m
float64 host_crosstrack_m
int8 host_lane_index
float64 host_speed_mps
float64 host_length_m
RoadwayObstacle[] obstacles
