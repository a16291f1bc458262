# A class-8 tractor-trailer (CARMA v2 also ran on Freightliner trucks).
length_m: 21.0
width_m: 2.6
height_m: 4.1
wheelbase_m: 14.0
max_speed_mps: 30.0
max_accel_mps2: 1.0
comfort_decel_mps2: 2.0
max_decel_mps2: 5.5
max_jerk_mps3: 6.0
actuator_lag_s: 0.8
