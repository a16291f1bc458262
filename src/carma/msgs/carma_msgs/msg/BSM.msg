# A BasicSafetyMessage in SI units: /<vehicle>/environment/bsm_inbound (from the Message node).
# Every quantity that J2735 can mark unavailable has a *_known flag; when the flag is false the
# value field is 0 and means nothing ("unknown, never a number").
uint8 TRANSMISSION_NEUTRAL=0
uint8 TRANSMISSION_PARK=1
uint8 TRANSMISSION_FORWARD=2
uint8 TRANSMISSION_REVERSE=3
uint8 TRANSMISSION_UNAVAILABLE=7
std_msgs/Header header            # stamp: time of reception (inbound) or of the state (outbound)
string temporary_id               # 8 uppercase hex characters (4 octets)
uint8 msg_count                   # 0..127, rolls over
uint16 sec_mark_ms                # ms within the UTC minute
bool sec_mark_known
float64 latitude_deg
float64 longitude_deg
bool position_known
float64 elevation_m
bool elevation_known
float64 semi_major_m              # 1-sigma position error ellipse
bool semi_major_known
float64 semi_minor_m
bool semi_minor_known
float64 orientation_deg           # of the semi-major axis, clockwise from north
bool orientation_known
uint8 transmission
float64 speed_mps
bool speed_known
float64 heading_deg               # clockwise from north
bool heading_known
float64 steering_wheel_angle_deg
bool steering_wheel_angle_known
float64 accel_long_mps2
bool accel_long_known
float64 accel_lat_mps2
bool accel_lat_known
float64 accel_vert_mps2
bool accel_vert_known
float64 yaw_rate_rps              # rad/s, positive counter-clockwise seen from above (ROS/ENU); J2735 sends clockwise positive
uint8 wheel_brakes                # J2735 BrakeAppliedStatus bits: 0x10 unavailable, 0x08 LF, 0x04 LR, 0x02 RF, 0x01 RR
bool brakes_applied               # any wheel brake active
float64 width_m
float64 length_m
bool size_known
bool path_prediction_known
float64 radius_of_curvature_m     # path prediction, positive = curving left (J2735 sign); see path_straight
bool path_straight
float64 path_confidence           # 0..1
