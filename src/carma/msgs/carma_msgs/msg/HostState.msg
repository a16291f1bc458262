# Fused host-vehicle state from sensor fusion: /<vehicle>/environment/host_state.
# All quantities SI; variances are the fusion's confidence.
std_msgs/Header header
float64 latitude_deg
float64 longitude_deg
float64 altitude_m
float64[9] position_covariance   # ENU, m^2, row-major
float64 heading_deg              # clockwise from north
float64 heading_variance_deg2
float64 speed_mps                # forward speed
float64 speed_variance
float64 accel_mps2
float64 yaw_rate_rps
float64 x_m                      # position in the vehicle's map frame (ENU at the map origin)
float64 y_m
bool position_valid
bool speed_valid
