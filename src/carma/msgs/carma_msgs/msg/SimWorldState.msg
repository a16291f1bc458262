# Simulated world: every vehicle's ground truth, on /sim/world_state (for observers, recording).
std_msgs/Header header
string road                # name of the road (carma.sim.roads)
uint32 step                # world steps since the start
uint32 collisions          # collisions so far
SimVehicleTruth[] vehicles
uint8[] kinds              # per vehicle: 0 traffic, 1 named human-driven, 2 CARMA
float64[] downtrack_m      # per vehicle: front bumper along the road's reference line
