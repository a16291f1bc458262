# Simulated world: something that happened, published by the world on /sim/events.
uint8 COLLISION=1
uint8 SPAWNED=2
uint8 LEFT=3
uint8 DRIVER_FAULT=4
uint8 DRIVER_OVERRIDE=5
uint8 LANE_CHANGE_STARTED=6
uint8 LANE_CHANGE_COMPLETED=7
uint8 LANE_CHANGE_ABANDONED=8
uint8 RADIO_DEGRADATION=9
uint8 SPEED_DISTURBANCE=10
uint8 ACC_SWITCH=11
uint8 RED_VIOLATION=12
std_msgs/Header header
uint8 kind
string kind_name           # the constant's name in lower case, e.g. "collision"
string[] vehicle_ids       # the vehicles (or radio nodes) involved
string detail              # one line for people
float64 value              # kind-specific number: collision relative speed (m/s), fault duration (s),
                           # red violation speed (m/s)
