# Simulated device bus: /<vehicle>/sim/surroundings, every world step.
std_msgs/Header header
string vehicle_id
SimObject[] objects
