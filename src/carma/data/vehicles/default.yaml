# Default vehicle characteristics: a mid-size passenger car (SI units).
# These are the only physical limits of the vehicle: guidance, the controller driver and the
# simulated world all take theirs from here.
length_m: 4.8
width_m: 1.9
height_m: 1.5
wheelbase_m: 2.9
max_speed_mps: 35.0
max_accel_mps2: 2.5
comfort_decel_mps2: 3.0
max_decel_mps2: 8.0
max_jerk_mps3: 10.0
actuator_lag_s: 0.5
radar_offset_m: [2.0, 0.0, 0.5]
