# Longitudinal command to the controller driver: /<vehicle>/drivers/controller/cmd.
# Limits are positive magnitudes; the controller never exceeds its own (the vehicle's) limits.
std_msgs/Header header
float64 speed_mps          # commanded speed
float64 max_accel_mps2     # acceleration magnitude limit to reach it when speeding up (0 = driver default)
float64 max_decel_mps2     # deceleration magnitude limit to reach it when slowing down (0 = driver default)
bool acc_active            # diagnostic: guidance's car-following (ACC) override lowered this command
bool safety_override       # the forward-collision guard replaced or lowered the plan's command
