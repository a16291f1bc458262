# The forward-collision guard acted (or stopped acting): /<vehicle>/guidance/safety_intervention.
# Published when an intervention starts, when its level changes and when it ends.
uint8 NONE=0              # released: the plan's command goes through again
uint8 LIMIT=1             # the commanded speed was lowered to keep the safe distance (comfort braking)
uint8 BRAKE=2             # braking harder than comfort, up to the vehicle's maximum deceleration
uint8 EMERGENCY_STOP=3    # full braking to a stop; guidance disengages once stopped
uint8 COLLISION=4         # contact with the object ahead could not be avoided
std_msgs/Header header
uint8 level
string reason                    # one line: what was ahead and why the guard acted
int64 object_id                  # roadway object that caused it (-1: none)
float64 gap_m                    # bumper-to-bumper distance to it
float64 safe_gap_m               # the safe-distance model's minimum at this moment
float64 host_speed_mps
float64 object_speed_mps
float64 commanded_speed_mps      # what the guard let through
float64 decel_mps2               # deceleration magnitude the guard asked for
