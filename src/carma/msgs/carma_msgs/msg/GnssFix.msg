# Position driver output: /<vehicle>/drivers/gnss/fix.
# Speed is in the device's own unit (speed_unit); sensor fusion normalises it to m/s.
uint8 STATUS_NO_FIX=0
uint8 STATUS_FIX=1
std_msgs/Header header
uint8 status
float64 latitude_deg
float64 longitude_deg
float64 altitude_m               # above the WGS-84 ellipsoid
float64[9] position_covariance   # ENU, m^2, row-major
float64 heading_deg              # vehicle heading (INS) or course over ground, clockwise from true north
float64 heading_variance_deg2
float64 speed                    # ground speed in speed_unit
string speed_unit                # "m/s", "mi/h", "km/h", "ft/s" or "kn"
float64 speed_variance           # in speed_unit squared
