# Simulated world: the state of one signalized intersection, on /sim/signals.
std_msgs/Header header
uint16 intersection_id
string name
float64 cycle_s
float64 cycle_time_s       # position in the fixed-time cycle
SimSignalGroup[] groups
