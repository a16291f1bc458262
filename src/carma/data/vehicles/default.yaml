# Default vehicle characteristics: a mid-size passenger car (SI units).
length_m: 4.8
width_m: 1.9
height_m: 1.5
wheelbase_m: 2.9
max_speed_mps: 35.0
max_accel_mps2: 2.5
max_decel_mps2: 4.0
max_jerk_mps3: 5.0
actuator_tau_s: 0.5
speed_pid: {kp: 0.8, ki: 0.05, kd: 0.0}
acc_pid: {kp: -2.0, ki: 0.0, kd: 0.1}
