# Simulated device bus: /<vehicle>/sim/actuator_cmd, from the controller driver to the world.
uint8 MODE_DISABLED=0
uint8 MODE_SPEED=1
uint8 MODE_ACCEL=2
std_msgs/Header header
string vehicle_id
uint8 mode
float64 speed_mps
float64 accel_mps2        # for MODE_SPEED: the acceleration limit to use (0 = vehicle default)
