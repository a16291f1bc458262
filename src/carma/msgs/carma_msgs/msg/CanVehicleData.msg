# CAN driver output: /<vehicle>/drivers/can/vehicle_data.
# Quantities are in the bus's own units; sensor fusion normalises them to SI.
std_msgs/Header header
float64 wheel_speed              # forward speed from the wheel sensors, in wheel_speed_unit
string wheel_speed_unit          # "m/s", "mi/h", "km/h", "ft/s" or "kn"
float64 wheel_speed_variance     # in wheel_speed_unit squared
float64 accel                    # longitudinal acceleration, in accel_unit
string accel_unit                # "m/s^2", "ft/s^2" or "g"
float64 yaw_rate                 # yaw rate from the stability-control sensor, in yaw_rate_unit, counter-clockwise (left) positive
string yaw_rate_unit             # "rad/s" or "deg/s"
bool yaw_rate_valid
float64 brake_position           # 0..1
float64 throttle_position        # 0..1
bool acc_switch_on
bool driver_override
