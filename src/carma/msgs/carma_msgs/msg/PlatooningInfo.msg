# The platooning plug-in's view of its platoon: /<vehicle>/guidance/platooning/info.
# Published with every STATUS period (10 Hz) while the plug-in is active, and on every
# state change.  What the operator UI shows and what the report reads (members over time,
# gaps, fallback time), so a recording holds the platoon as each vehicle saw it.
uint8 STANDBY=0
uint8 LEADER=1
uint8 LEADER_WAITING=2
uint8 CANDIDATE_FOLLOWER=3
uint8 FOLLOWER=4
std_msgs/Header header
uint8 state
string platoon_id                # the UUID carried as plan id by STATUS / INFO / DEPART ("" in STANDBY)
string leader_id                 # static id of the platoon leader (the host itself when leading)
string following_id              # member the control law tracks ("" when not following)
uint8 size                       # members, the host included
uint8 size_limit                 # maximum platoon size
uint8 host_position              # 0: leader, 1: first follower, ...
string[] members                 # static ids, leader first, as the host knows them
bool cacc_active                 # the CACC law commands the host
bool fallback                    # a member on radar ACC: the followed vehicle's data are stale
float64 time_gap_s               # the gap policy's time gap h
float64 desired_gap_m            # policy gap to the vehicle directly ahead, r + h v (NaN when leading)
float64 actual_gap_m             # bumper-to-bumper gap to the vehicle directly ahead (radar; NaN: none)
float64 data_age_s               # age of the followed member's newest data (NaN: none)
float64 host_cmd_speed_mps       # the speed the host is commanded
float64 host_accel_cmd_mps2      # the acceleration it sends in STATUS (ACCEL)
