# What the vehicle can do now, from the interface manager's capability model:
# /<vehicle>/interface_manager/capabilities, on every change and every second.
# A capability is OK when a bound driver that provides it is healthy (OPERATIONAL, or
# DEGRADED where the model allows it) and its data streams are fresh.
std_msgs/Header header
bool position                  # localisation (GNSS, possibly bridged by dead reckoning)
bool forward_sensing           # a forward object sensor (radar): critical for longitudinal automation
bool lon_control               # longitudinal controller
bool lat_control               # lateral controller (fake steering driver in v2)
bool v2x                       # DSRC radio
bool cellular
string[] reasons               # one line per missing or degraded capability, e.g. "forward_sensing: /veh1/drivers/radar FAULT (no data for 1.2 s)"
