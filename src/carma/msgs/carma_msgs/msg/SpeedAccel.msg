# Longitudinal command to the controller driver: /<vehicle>/drivers/controller/cmd.
std_msgs/Header header
float64 speed_mps          # commanded speed
float64 max_accel_mps2     # acceleration magnitude limit to reach it (0 = driver default)
bool acc_active            # diagnostic: guidance's car-following (ACC) override lowered this command
