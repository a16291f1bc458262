# Simulated device bus: /<vehicle>/sim/faults, a device fault the simulated driver must show.
std_msgs/Header header
string vehicle_id
string device              # gnss, radar, controller, comms, can, cellular, steering
string kind                # dropout (no output), fault (reports FAULT), off (reports OFF)
float64 duration_s         # 0 = until the end of the run
