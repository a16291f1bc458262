# Controller driver's robotic-control report: /<vehicle>/drivers/controller/robot_status.
std_msgs/Header header
bool robot_enabled         # the controller accepts commands (operator armed it)
bool robot_active          # commands are being applied to the actuators
bool driver_override       # the human took over (brake tap)
