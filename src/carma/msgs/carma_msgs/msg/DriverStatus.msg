# Published by every driver at 1 Hz on the discovery topic /<vehicle>/drivers/discovery.
uint8 OFF=0
uint8 OPERATIONAL=1
uint8 DEGRADED=2
uint8 FAULT=3
std_msgs/Header header
string name            # fully qualified node name of the driver
uint8 status
string[] capabilities  # categories: can, sensor, position, comms (+ dsrc | cellular), lon_controller, lat_controller, ...
string[] api           # fully qualified topic and service names the driver offers
string message         # human-readable health detail (POST result, last fault)
