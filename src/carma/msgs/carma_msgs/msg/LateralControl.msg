# Lateral command to the lateral controller (the fake steering driver in v2):
# /<vehicle>/drivers/steering/cmd.
uint8 KEEP_LANE=0
uint8 CHANGE_LANE_LEFT=1
uint8 CHANGE_LANE_RIGHT=2
std_msgs/Header header
uint8 maneuver
int8 target_lane           # lane index the maneuver ends in (0 = rightmost), -1 unknown
float64 end_downtrack_m    # where the maneuver should be complete
