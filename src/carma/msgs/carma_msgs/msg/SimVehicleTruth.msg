# Simulated device bus: ground truth of one vehicle, published by the world at every
# step on /<vehicle>/sim/truth.  Simulated drivers turn it into device outputs.
std_msgs/Header header
string vehicle_id
float64 latitude_deg
float64 longitude_deg
float64 altitude_m
float64 heading_deg        # clockwise from true north
float64 speed_mps
float64 accel_mps2
float64 yaw_rate_rps
int8 lane_index            # 0 = rightmost lane, -1 when off the road
float64 length_m
float64 width_m
float64 brake_pedal        # 0..1 driver brake pedal
float64 throttle_pedal     # 0..1
bool acc_switch_on         # operator's ACC/automation switch
bool driver_override       # driver touched brake (disengages guidance)
bool actuators_enabled     # the robotic controller currently holds the pedals
