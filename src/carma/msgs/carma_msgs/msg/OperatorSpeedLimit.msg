# A speed limit for the host set by the operator (or an infrastructure speed advisory relayed
# through the Operator UI): /<vehicle>/ui/speed_limit.  Guidance keeps the latest one; the
# Cruising plug-in never plans above it, from the start of the next trajectory on.
# Each message replaces the previous one; active false clears the limit (the vehicle returns
# to the route's limits at the accel_mps2 of the limit that was in force).
std_msgs/Header header
bool active                   # false: no operator limit (speed and rates are ignored)
float64 speed_mps             # the limit [m/s], >= 0
float64 accel_mps2            # rate for speeding up to it [m/s^2]; 0 = the vehicle's limit
float64 decel_mps2            # rate for slowing down to it [m/s^2]; 0 = the vehicle's limit
string source                 # who set it (e.g. /veh1/ui/operator)
